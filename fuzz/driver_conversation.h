// The conversation of the driver answers fuzzer (driver_answers_fuzzer.cc),
// after the hello of DriverCell::Connect: one request of every kind, as a
// run asks them. make_corpus.cc records the sim driver's answers to it, so
// that the seeds carry a conversation past its first answer.
#ifndef BEAMCAL_FUZZ_DRIVER_CONVERSATION_H_
#define BEAMCAL_FUZZ_DRIVER_CONVERSATION_H_

#include "core/cell.h"
#include "sim/scenario.h"

namespace beamcal {

// Every answer is used or refused; the results only matter to the cell.
inline void Converse(const Scenario& scenario, Cell* cell) {
  cell->MountTool(scenario.tools.front().name);
  cell->MoveFlange(scenario.start_base_from_flange);
  SensorAxes q;
  q.z = 40.0;
  cell->MoveAxes(q);
  cell->ReadBeams();
  cell->Scan(ScanAxis::kX, 10.0);
  cell->Scan(ScanAxis::kTheta, 90.0);
  LocateRequest blind;
  cell->Locate(blind);
  LocateRequest expected;
  expected.expected_tcp_in_sensor = cell->Axes().Position();
  expected.two_way = true;
  cell->Locate(expected);
}

}  // namespace beamcal

#endif  // BEAMCAL_FUZZ_DRIVER_CONVERSATION_H_
