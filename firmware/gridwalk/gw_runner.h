// gridwalk firmware: the plan runner. Walks a motion plan call by call, from the neutral pose, never reading
// past its end, from its first call or from any later one (resume). Plain C++, shared by the UNO build and the
// host tests.
#ifndef GW_RUNNER_H
#define GW_RUNNER_H

#include <stdint.h>

#include "gw_motion.h"

class GwRunnerIo : public GwPlatform {
 public:
  // Called before the first call of each plan step walked: i is 1-based, n the number of steps.
  virtual void log_step(uint16_t i, uint16_t n, uint8_t prim, uint16_t count) = 0;
};

enum GwRunError {
  GW_RUN_OK = 0,
  GW_RUN_BAD_PLAN = 0x80  // a step code outside 0..GW_PLAN_CODE_STAND or a zero count
};

// A plan: the one compiled into the firmware (dataArray.h) or one received over the link (gw_store).
class GwPlanSource {
 public:
  virtual uint16_t len() const = 0;
  virtual uint8_t prim(uint16_t i) const = 0;   // 0xFF past the end
  virtual uint16_t count(uint16_t i) const = 0; // 0 past the end
};

// The compiled-in plan of dataArray.h.
class GwFlashPlan : public GwPlanSource {
 public:
  uint16_t len() const;
  uint8_t prim(uint16_t i) const;
  uint16_t count(uint16_t i) const;
};

// 0 if every step of the plan names a known primitive (or the stand) with count >= 1.
uint8_t gw_plan_check(uint16_t *bad_step);
uint8_t gw_plan_check(const GwPlanSource &plan, uint16_t *bad_step);
uint16_t gw_plan_len();
uint8_t gw_plan_prim_at(uint16_t i);
uint16_t gw_plan_count_at(uint16_t i);

// A walk through a plan, one gait call at a time, on the plan clock (t = 0 at begin()).
class GwRunner {
 public:
  // Checks the plan, stands in neutral at plan time 0 and puts the cursor on call `from` (0-based, counted
  // over the whole plan). Returns 0, GW_RUN_BAD_PLAN or a pose-write error.
  uint8_t begin(GwRunnerIo &io, GwMover &mv, const GwPlanSource &plan, uint32_t from);
  bool finished() const { return step_ >= plan_->len(); }
  // Walks the next call; logs its step first when the call opens the step or the walk.
  uint8_t next(GwRunnerIo &io, GwMover &mv);
  // After the last call: stand in neutral if the last gait did not end there (a no-op for a valid profile).
  uint8_t finish(GwRunnerIo &io, GwMover &mv);
  uint16_t step() const { return step_; }          // the step of the next call
  uint16_t call_in_step() const { return call_; }  // calls of that step already walked
  uint32_t done() const { return done_; }          // calls walked since the start of the plan

 private:
  const GwPlanSource *plan_;
  uint16_t step_, call_;
  uint32_t done_;
  bool logged_;
};

// The compiled-in plan, whole, from its first call: neutral at t = 0, every step's calls, then neutral again
// if the last gait did not end there. Returns 0, GW_RUN_BAD_PLAN or a pose-write error.
uint8_t gw_run_plan(GwRunnerIo &io, GwMover &mv);

#endif
