// One function per beamcal command; each returns the process exit status.
#ifndef BEAMCAL_CLI_COMMANDS_H_
#define BEAMCAL_CLI_COMMANDS_H_

#include <string>

#include "core/status.h"

namespace beamcal::cli {

int RunValidate();
int RunEstimate();
int RunSimulate();
int RunPlan();
int RunDemo();
int RunBench();
int RunRun();
int RunSimDriver();
int RunExport();
int RunCheck();
int RunHistory();
// plan / simulate with --plan=check (cli/check_simulation.cc).
int RunPlanCheck();
int RunSimulateCheck();
int RunSimulateFixedBeam();

// Prints "beamcal: <message>" on stderr and returns the status' exit code.
int Fail(const Status& status);

}  // namespace beamcal::cli

#endif  // BEAMCAL_CLI_COMMANDS_H_
