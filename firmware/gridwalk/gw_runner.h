// gridwalk firmware: the plan runner. Runs the motion plan of dataArray.h exactly once, from the
// neutral pose, never reading past its end. Plain C++, shared by the UNO build and the host tests.
#ifndef GW_RUNNER_H
#define GW_RUNNER_H

#include <stdint.h>

#include "gw_motion.h"

class GwRunnerIo : public GwPlatform {
 public:
  // Called before each plan step: i is 1-based, n the number of steps.
  virtual void log_step(uint16_t i, uint16_t n, uint8_t prim, uint16_t count) = 0;
};

enum GwRunError {
  GW_RUN_OK = 0,
  GW_RUN_BAD_PLAN = 0x80  // a step code outside 0..GW_PLAN_CODE_STAND or a zero count
};

// 0 if every step of the plan names a known primitive with count >= 1.
uint8_t gw_plan_check(uint16_t *bad_step);
uint16_t gw_plan_len();
uint8_t gw_plan_prim_at(uint16_t i);
uint16_t gw_plan_count_at(uint16_t i);

// The whole run on the plan clock: neutral at t = 0, then every step's gait calls, then neutral
// again if the last gait did not end there. Returns 0, GW_RUN_BAD_PLAN or a pose-write error.
uint8_t gw_run_plan(GwRunnerIo &io, GwMover &mv);

#endif
