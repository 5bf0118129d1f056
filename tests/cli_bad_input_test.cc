// Every command on bad input: exit 2 with the message of FORMAT.md (the
// file, the observation id, the field), nothing written to --out, no crash
// (a signal shows as exit 128 + n), no hang (ctest's timeout) and bounded
// memory (the peak RSS of the runs).
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "bench/simulation.h"
#include "core/session_io.h"
#include "tests/test_util.h"

namespace beamcal {
namespace {

namespace fs = std::filesystem;

// Peak RSS of any beamcal run so far. Reading is bounded by one observation
// (or the rest of the file) of JSON at a time, 16 MiB, plus the session: the
// 50 MB inputs below peak at about 80-150 MB in a Release build (the text of
// a 50 MB string is held twice while it is lexed and moved); the sanitizers
// add their shadow memory and a 256 MB quarantine. The whole-document reader
// this replaced took 934 MB for the 50 MB array.
constexpr long kMaxRssMb = 512;

long PeakChildRssMb() {
  struct rusage usage;
  getrusage(RUSAGE_CHILDREN, &usage);
  return usage.ru_maxrss / 1024;
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "no \"" << from << "\" to replace";
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// A JSON array of n zeros.
std::string Zeros(size_t n) {
  std::string s = "[0";
  s.reserve(2 * n + 1);
  for (size_t i = 1; i < n; ++i) s += ",0";
  return s + "]";
}

class CliBadInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir();
    good_ = ReadAll(TestDataDir() + "/good/format_example.json");
    ASSERT_FALSE(good_.empty());
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A good, estimable session (the paper's plan on the simulator).
  std::string GoodSession(const std::string& path, uint64_t seed) {
    SimulationOptions o;
    o.seed = seed;
    const StatusOr<TrialSession> trial = SimulateTrial(o);
    EXPECT_TRUE(trial.ok()) << trial.status().message();
    EXPECT_TRUE(trial.ok() && WriteSessionFile(trial->session, path).ok());
    return path;
  }

  // `command` (validate or estimate) on the file `path`: exit 2, the message
  // names the file and holds `fragment`, nothing on stdout, nothing at --out.
  void ExpectRefused(const std::string& command, const std::string& path,
                     const std::string& fragment) {
    const std::string out = dir_ + "/out.json";
    const std::string flags = command == "estimate" ? " --out=" + out : "";
    const CommandOutput r = RunBeamcal(command + " --session=" + path + flags);
    EXPECT_EQ(r.exit_code, 2) << command << " " << path << ": " << r.err;
    EXPECT_EQ(r.err.rfind("beamcal: " + path, 0), 0u) << "the message names the file: " << r.err;
    EXPECT_NE(r.err.find(fragment), std::string::npos) << command << " " << path << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_FALSE(fs::exists(out)) << command << " wrote --out for " << path;
  }

  // Both commands that read a session.
  void ExpectBothRefuse(const std::string& name, const std::string& text,
                        const std::string& fragment) {
    const std::string path = dir_ + "/" + name;
    WriteText(path, text);
    for (const char* command : {"validate", "estimate"}) ExpectRefused(command, path, fragment);
  }

  // A usage error: exit 2 with `fragment`, and `out` (a path the command
  // was told to write) does not exist.
  void ExpectUsageError(const std::string& args, const std::string& fragment,
                        const std::string& out) {
    const CommandOutput r = RunBeamcal(args);
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find(fragment), std::string::npos) << args << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << args << " wrote " << out;
  }

  std::string dir_;
  std::string good_;  // tests/data/good/format_example.json
};

// The corpus of validate (tests/data/bad) gives the same messages through
// estimate, and writes nothing.
TEST_F(CliBadInputTest, EstimateRejectsEveryMalformedSessionOfTheCorpus) {
  const std::string dir = TestDataDir() + "/bad";
  std::ifstream manifest(dir + "/expected.tsv");
  std::string line;
  int cases = 0;
  while (std::getline(manifest, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t tab = line.find('\t');
    ExpectRefused("estimate", dir + "/" + line.substr(0, tab), line.substr(tab + 1));
    ++cases;
  }
  EXPECT_GE(cases, 38);
}

// Numbers that overflow to infinity (JSON has no NaN or Inf), the literals
// themselves, and finite numbers too large for a cell.
TEST_F(CliBadInputTest, OverflowingAndNonFiniteNumbers) {
  const std::string tcp = "[0.1, -0.2, 40.5]";  // observations[0].tcp_S, line 26 of the example.
  const struct {
    const char* name;
    std::string from, to, fragment;
  } cases[] = {
      {"overflow.json", tcp, "[0.1, 1e999, 40.5]",
       "overflow.json:26:22: malformed JSON: number overflow parsing '1e999'"},
      {"negative_overflow.json", "[612.0, 140.2, 701.5]", "[-1e400, 140.2, 701.5]",
       "malformed JSON: number overflow parsing '-1e400'"},
      {"sigma_overflow.json", "\"sigma_tcp\": 0.01", "\"sigma_tcp\": 1e999",
       "number overflow parsing '1e999'"},
      {"nan.json", tcp, "[NaN, -0.2, 40.5]", "malformed JSON"},
      {"infinity.json", tcp, "[Infinity, -0.2, 40.5]", "malformed JSON"},
      {"huge.json", tcp, "[0.1, -0.2, 1e300]",
       "observations[0] (id \"start\"): tcp_S[2]: 1e+300 is out of range"},
      {"tiny_sigma.json", "\"sigma_edge\": 0.01", "\"sigma_edge\": 1e-300",
       "sensor.sigma_edge: 1e-300 mm is below 1e-09 mm"},
  };
  for (const auto& c : cases) ExpectBothRefuse(c.name, Replace(good_, c.from, c.to), c.fragment);
}

TEST_F(CliBadInputTest, TruncatedFilesAtEveryTenth) {
  for (int tenth = 1; tenth < 10; ++tenth) {
    const std::string name = "truncated_" + std::to_string(tenth) + ".json";
    ExpectBothRefuse(name, good_.substr(0, good_.size() * tenth / 10), name + ":");
    ExpectBothRefuse(name, good_.substr(0, good_.size() * tenth / 10), "malformed JSON");
  }
}

TEST_F(CliBadInputTest, EmptyAndNonTextFiles) {
  ExpectBothRefuse("empty.json", "", "the file is empty");
  ExpectBothRefuse("blank.json", " \n\t\n", "malformed JSON");
  ExpectBothRefuse(
      "not_utf8.json", Replace(good_, "\"arc0-03\"", "\"arc\xff\xfe-03\""),
      "malformed JSON: syntax error while parsing value - invalid string: ill-formed UTF-8 byte");
  ExpectBothRefuse("nul.json",
                   Replace(good_, "\"stage\": \"arc\"", std::string("\"stage\": \0\"arc\"", 15)),
                   "malformed JSON: a NUL byte");
  // UTF-16 (what some editors save): not JSON in UTF-8.
  std::string utf16 = "\xff\xfe";
  for (char c : good_.substr(0, 200)) utf16 += std::string{c, '\0'};
  ExpectBothRefuse("utf16.json", utf16, "malformed JSON");
  ExpectBothRefuse("binary.json",
                   std::string("\x7f"
                               "ELF\x02\x01\x01\0\0\0",
                               10),
                   "malformed JSON");
}

TEST_F(CliBadInputTest, DeepNesting) {
  ExpectBothRefuse("deep_arrays.json", std::string(100000, '[') + std::string(100000, ']'),
                   "JSON nested deeper than 32 levels");
  std::string objects;
  for (int i = 0; i < 100000; ++i) objects += "{\"a\":";
  objects += "1" + std::string(100000, '}');
  ExpectBothRefuse("deep_objects.json", objects, "JSON nested deeper than 32 levels");
  // Inside an observation.
  ExpectBothRefuse("deep_in_observation.json",
                   Replace(good_, "\"stage\": \"arc\"",
                           "\"stage\": " + std::string(40, '[') + std::string(40, ']')),
                   "JSON nested deeper than 32 levels");
  EXPECT_LE(PeakChildRssMb(), kMaxRssMb);
}

// Huge inputs are refused early, in bounded memory and time.
TEST_F(CliBadInputTest, HugeArraysObjectsAndStrings) {
  // A 50 MB array where 3 numbers belong.
  ExpectBothRefuse("huge_array.json", Replace(good_, "[0.1, -0.2, 40.5]", Zeros(25000000)),
                   "observations[0] (id \"start\"): tcp_S: too large: more than 16 MiB of JSON in "
                   "one observation");
  // 2 million keys in an unknown field (the whole-document reader took
  // quadratic time on these).
  std::string keys = "{";
  for (int i = 0; i < 2000000; ++i) keys += (i ? ",\"k" : "\"k") + std::to_string(i) + "\":0";
  keys += "}";
  ExpectBothRefuse("huge_object.json",
                   Replace(good_, "\"priors\": {", "\"extra\": " + keys + ",\n  \"priors\": {"),
                   "too large: more than 16 MiB of JSON in the file outside the observations");
  // A 50 MB id.
  ExpectBothRefuse("huge_string.json",
                   Replace(good_, "\"arc0-03\"", "\"" + std::string(50000000, 'x') + "\""),
                   "observations[1]: id: too large");
  // 200,000 tools, and 100.
  std::string tools;
  for (int i = 0; i < 200000; ++i) tools += ",\"t" + std::to_string(i) + "\": {\"radius\": 0.6}";
  ExpectBothRefuse("many_tools.json",
                   Replace(good_, "\"ref\":   {", tools.substr(1) + ",\"ref\": {"),
                   "too large: more than 16 MiB of JSON in the file outside the observations");
  ExpectBothRefuse(
      "hundred_tools.json",
      Replace(good_, "\"ref\":   {", tools.substr(1, tools.find(",\"t98\"") - 1) + ",\"ref\": {"),
      "tools: 100 tools; a session may name at most 64");
  std::printf("peak RSS of the runs: %ld MB\n", PeakChildRssMb());
  EXPECT_LE(PeakChildRssMb(), kMaxRssMb);
}

TEST_F(CliBadInputTest, DuplicateKeysAreAmbiguous) {
  ExpectBothRefuse("duplicate_field.json",
                   Replace(good_, "\"tcp_S\": [0.1, -0.2, 40.5]",
                           "\"tcp_S\": [0.1, -0.2, 40.5], \"tcp_S\": [1, 2, 3]"),
                   "observations[0] (id \"start\"): tcp_S: duplicate key");
  ExpectBothRefuse("duplicate_top.json",
                   Replace(good_, "\"version\": 1,", "\"version\": 1, \"version\": 1,"),
                   "version: duplicate key");
}

// Observations before the header are read in a second pass, with the same
// messages.
TEST_F(CliBadInputTest, ObservationsBeforeTheHeaderGetTheSameMessages) {
  const size_t obs = good_.find("  \"observations\"");
  const size_t truth = good_.find("  \"truth\"");
  ASSERT_NE(obs, std::string::npos);
  ASSERT_NE(truth, std::string::npos);
  const std::string reordered =
      "{\n" + good_.substr(obs, truth - obs) + good_.substr(2, obs - 2) + good_.substr(truth);
  ExpectBothRefuse(
      "reordered.json",
      Replace(reordered, "\"q_wxyz\": [0.0, 1.0, 0.0, 0.0]", "\"q_wxyz\": [0.0, 1.0, 0.5, 0.0]"),
      "observations[0] (id \"start\"): flange.q_wxyz: norm 1.12 is not 1");
  // Valid when reordered: validate reads it.
  WriteText(dir_ + "/reordered_good.json", reordered);
  const CommandOutput r = RunBeamcal("validate --session=" + dir_ + "/reordered_good.json");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("observations: 3"), std::string::npos) << r.out;
}

// A folder with one bad session among good ones: the good ones are estimated
// and written, the bad one is reported, the exit status says so.
TEST_F(CliBadInputTest, FolderWithOneBadSessionAmongGoodOnes) {
  const std::string in = dir_ + "/sessions", out = dir_ + "/results";
  fs::create_directories(in);
  GoodSession(in + "/a.json", 1);
  fs::copy_file(TestDataDir() + "/bad/quaternion_norm.json", in + "/b.json");
  GoodSession(in + "/c.json", 2);
  const CommandOutput r = RunBeamcal("estimate --session=" + in + " --out=" + out);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(
      r.err.find(in +
                 "/b.json: observations[1] (id \"arc0-03\"): flange.q_wxyz: norm 0.906 is not 1"),
      std::string::npos)
      << r.err;
  EXPECT_NE(r.out.find(in + "/a.json: joint"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(in + "/c.json: joint"), std::string::npos) << r.out;
  for (const char* name : {"a.json", "c.json"}) {
    const StatusOr<CalibrationResult> result = ReadResultFile(out + "/" + name);
    EXPECT_TRUE(result.ok()) << name << ": " << result.status().message();
  }
  EXPECT_FALSE(fs::exists(out + "/b.json"));

  // An unobservable session among good ones: exit 3, the others written.
  fs::remove(in + "/b.json");
  fs::remove_all(out);
  WriteText(in + "/b.json", good_);  // Two located TCPs: no initial estimate.
  const CommandOutput three = RunBeamcal("estimate --session=" + in + " --out=" + out);
  EXPECT_EQ(three.exit_code, 3) << three.err;
  EXPECT_TRUE(fs::exists(out + "/a.json") && fs::exists(out + "/c.json") &&
              !fs::exists(out + "/b.json"));
}

TEST_F(CliBadInputTest, BadFlagValuesOfEveryCommand) {
  const std::string out = dir_ + "/out.json", out_dir = dir_ + "/bench";
  const std::string session = GoodSession(dir_ + "/good.json", 1);
  fs::create_directories(dir_ + "/empty");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"simulate --sigma-edge=-1", "--sigma-edge: -1.000000 is not in [0, 1] mm"},
      {"simulate --sigma-edge=nan", "--sigma-edge: nan is not in [0, 1] mm"},
      {"simulate --sigma-edge=1e999", "bad value \"1e999\" for --sigma-edge"},
      {"simulate --sigma-edge=abc", "bad value \"abc\" for --sigma-edge (double)"},
      {"simulate --target-mm=0", "--target-mm: 0.000000 is not a positive number of mm"},
      {"simulate --target-mm=inf", "--target-mm: inf is not a positive number of mm"},
      {"simulate --seed=-1", "bad value \"-1\" for --seed (uint64)"},
      {"simulate --scenario=moon", "--scenario: \"moon\" is not one of paper, random"},
      {"simulate --robot-mm=0.00002", "--robot-mm: 2e-05 is not 0 or in [0.0001, 5] mm"},
      {"simulate --robot-deg=2", "--robot-deg: 2 is not 0 or in [0.0001, 1] deg"},
      {"simulate --plan=shortest", "--plan:"},
      {"simulate --spurious=nan", "--spurious: a probability in [0, 1]"},
      {"simulate --latency-ms=-1", "--latency-ms: in [0, 1000]"},
      {"simulate --two-way=maybe", "bad value \"maybe\" for --two-way (bool)"},
      {"simulate --trials=3", "unknown flag --trials for beamcal simulate"},
      {"plan --sigma-edge=0", "--sigma-edge: the predicted precision needs a noise level above 0"},
      {"plan --target-mm=-1 --plan=minimal",
       "--target-mm: -1.000000 is not a positive number of mm"},
      {"estimate --session=" + session + " --method=fastest",
       "--method: unknown method \"fastest\""},
      {"estimate --session=" + session + " --loss=l1",
       "--loss: \"l1\" is not one of none, huber, cauchy"},
      {"estimate --session=" + session + " --threads=-1", "--threads: 0 (all cores) or more"},
      {"estimate --session=" + session + " --estimate-radius",
       "--estimate-radius needs --method=joint-edges"},
      {"estimate --session=", "estimate needs --session=FILE, a folder or a list"},
      {"estimate --session=" + dir_ + "/missing.json", dir_ + "/missing.json: no such file"},
      {"estimate --session=" + dir_ + "/empty", "no *.json sessions in the folder"},
  };
  for (const auto& [args, fragment] : cases)
    ExpectUsageError(args + " --out=" + out, fragment, out);
  const std::vector<std::pair<std::string, std::string>> bench_cases = {
      {"bench --trials=0", "--trials: 1 to 10000000"},
      {"bench --trials=99999999999", "bad value \"99999999999\" for --trials (int32)"},
      {"bench --threads=-3", "--threads: 0 (all cores) or more"},
      {"bench --scenario=moon",
       "--scenario: \"moon\" is not one of paper, noise, arc-sweep, random, random-minimal, "
       "spurious, robot-noise, fixed-beam, fixed-beam-latency, fixed-beam-minimal, all"},
      {"bench --scenario=paper,,noise", "--scenario: \"\" is not one of paper"},
      {"bench --plots=maybe", "bad value \"maybe\" for --plots (bool)"},
  };
  for (const auto& [args, fragment] : bench_cases)
    ExpectUsageError(args + " --out=" + out_dir, fragment, out_dir);
  ExpectUsageError("bench --trials=1", "bench needs --out=DIR", out_dir);
  WriteText(out, "a file");
  ExpectUsageError("bench --trials=1 --out=" + out, "is a file; bench writes a folder", out_dir);
  fs::remove(out);
  ExpectUsageError("simulate", "simulate needs --out=FILE", out);
  // demo writes nothing; its bad values are refused before it simulates.
  for (const auto& [args, fragment] : std::vector<std::pair<std::string, std::string>>{
           {"demo --sigma-edge=-1", "--sigma-edge: -1.000000 is not in [0, 1] mm"},
           {"demo --sigma-edge=nan", "--sigma-edge: nan is not in [0, 1] mm"},
           {"demo --seed=abc", "bad value \"abc\" for --seed"},
           {"demo --out=x.json", "unknown flag --out for beamcal demo"}}) {
    const CommandOutput r = RunBeamcal(args);
    EXPECT_EQ(r.exit_code, 2) << args << ": " << r.err;
    EXPECT_NE(r.err.find(fragment), std::string::npos) << args << ": " << r.err;
  }
}

// --out into a folder that does not exist, or onto a folder: refused before
// any work, and the folder is not created.
TEST_F(CliBadInputTest, OutIntoAMissingFolderOrOntoAFolder) {
  const std::string session = GoodSession(dir_ + "/good.json", 1);
  const std::string missing = dir_ + "/missing/out.json";
  for (const std::string& command :
       {"estimate --session=" + session, std::string("simulate"), std::string("plan")}) {
    ExpectUsageError(command + " --out=" + missing,
                     "--out: " + missing + ": the folder " + dir_ + "/missing does not exist",
                     dir_ + "/missing");
    ExpectUsageError(command + " --out=" + dir_,
                     "--out: " + dir_ + ": is a folder; give a file name", dir_ + "/x");
  }
  // Several sessions: --out is a folder, created when missing...
  const std::string second = GoodSession(dir_ + "/other.json", 2);
  const CommandOutput r = RunBeamcal("estimate --session=" + session + "," + second +
                                     " --out=" + dir_ + "/new/results");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ + "/new/results/good.json") &&
              fs::exists(dir_ + "/new/results/other.json"));
  // ... and never a file, nor a place where two results of one name collide.
  ExpectUsageError("estimate --session=" + session + "," + second + " --out=" + session,
                   "with several sessions --out is a folder", dir_ + "/x");
  // Standard output takes one result (before, "-" became a folder of that name).
  ExpectUsageError("estimate --session=" + session + "," + second + " --out=-",
                   "--out=-: standard output takes one result", "-");
  fs::create_directories(dir_ + "/copy");
  fs::copy_file(session, dir_ + "/copy/good.json");
  ExpectUsageError(
      "estimate --session=" + session + "," + dir_ + "/copy --out=" + dir_ + "/collide",
      "would both be written to " + dir_ + "/collide/good.json", dir_ + "/collide");
}

}  // namespace
}  // namespace beamcal
