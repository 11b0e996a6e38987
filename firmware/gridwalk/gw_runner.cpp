// gridwalk firmware: the plan runner. See gw_runner.h.
#include "gw_size.h"  // first: the code-size options
#include "gw_runner.h"

#include "dataArray.h"
#include "gw_robot.h"

// The plan arrays must hold exactly GW_PLAN_LEN entries: the runner never reads past them.
static_assert(GW_PLAN_LEN >= 1, "dataArray.h: the motion plan is empty");
static_assert(sizeof(gw_plan_prim) / sizeof(gw_plan_prim[0]) == GW_PLAN_LEN, "gw_plan_prim size != GW_PLAN_LEN");
static_assert(sizeof(gw_plan_count) / sizeof(gw_plan_count[0]) == GW_PLAN_LEN, "gw_plan_count size != GW_PLAN_LEN");
// A plan step may stand still (calibration plans): the stand gait's code, right after the primitives.
#ifndef GW_PLAN_CODE_STAND
#define GW_PLAN_CODE_STAND GW_PRIM_COUNT
#endif
static_assert(GW_PLAN_CODE_STAND == GW_GAIT_STAND, "dataArray.h and gw_profile.h disagree on the stand code");
static_assert(GW_N_JOINTS == GW_NJ, "gw_profile.h: not a 12-servo robot");

uint16_t gw_plan_len() { return GW_PLAN_LEN; }
uint8_t gw_plan_prim_at(uint16_t i) { return i < GW_PLAN_LEN ? gwr_read_u8(&gw_plan_prim[i]) : 0xFF; }
uint16_t gw_plan_count_at(uint16_t i) { return i < GW_PLAN_LEN ? gwr_read_u16(&gw_plan_count[i]) : 0; }

uint16_t GwFlashPlan::len() const { return gw_plan_len(); }
uint8_t GwFlashPlan::prim(uint16_t i) const { return gw_plan_prim_at(i); }
uint16_t GwFlashPlan::count(uint16_t i) const { return gw_plan_count_at(i); }

uint8_t gw_plan_check(const GwPlanSource &plan, uint16_t *bad_step) {
  for (uint16_t i = 0; i < plan.len(); i++) {
    if (plan.prim(i) > GW_PLAN_CODE_STAND || plan.count(i) == 0) {
      if (bad_step) *bad_step = i;
      return GW_RUN_BAD_PLAN;
    }
  }
  return GW_RUN_OK;
}

uint8_t gw_plan_check(uint16_t *bad_step) {
  GwFlashPlan flash;
  return gw_plan_check(flash, bad_step);
}

static bool same_counts(const float *a, const float *b) {
  for (uint8_t j = 0; j < GW_NJ; j++) {
    if (gw_deg_to_counts(a[j]) != gw_deg_to_counts(b[j])) return false;
  }
  return true;
}

uint8_t GwRunner::begin(GwRunnerIo &io, GwMover &mv, const GwPlanSource &plan, uint32_t from) {
  plan_ = &plan;
  step_ = 0;
  call_ = 0;
  done_ = 0;
  logged_ = false;
  if (gw_plan_check(plan, 0)) {
    step_ = plan.len();
    return GW_RUN_BAD_PLAN;
  }
  // the cursor: skip `from` finished calls
  while (step_ < plan.len() && done_ + plan.count(step_) <= from) {
    done_ += plan.count(step_);
    step_++;
  }
  if (step_ < plan.len()) {
    call_ = (uint16_t)(from - done_);
    done_ = from;
  }
  float neutral[GW_NJ];
  gw_neutral_deg(neutral);
  uint16_t counts[GW_NJ];
  gw_pose_counts(neutral, counts);
  mv.reset(neutral, 0);
  io.wait_until(0);
  return io.write_pose(counts);
}

uint8_t GwRunner::next(GwRunnerIo &io, GwMover &mv) {
  if (finished()) return GW_RUN_OK;
  const uint8_t prim = plan_->prim(step_);
  const uint16_t count = plan_->count(step_);
  if (call_ == 0 || !logged_) io.log_step((uint16_t)(step_ + 1), plan_->len(), prim, count);
  logged_ = true;
  const uint8_t err = gw_gait_call(io, mv, prim);
  if (err) return err;
  done_++;
  if (++call_ >= count) {
    call_ = 0;
    step_++;
  }
  return GW_RUN_OK;
}

uint8_t GwRunner::finish(GwRunnerIo &io, GwMover &mv) {
  float neutral[GW_NJ];
  gw_neutral_deg(neutral);
  if (same_counts(mv.pose(), neutral)) return GW_RUN_OK;
  return gw_gait_call(io, mv, GW_GAIT_STAND);
}

uint8_t gw_run_plan(GwRunnerIo &io, GwMover &mv) {
  GwFlashPlan flash;
  GwRunner run;
  uint8_t err = run.begin(io, mv, flash, 0);
  while (!err && !run.finished()) err = run.next(io, mv);
  return err ? err : run.finish(io, mv);
}
