// gridwalk firmware: the plan runner. See gw_runner.h.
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

uint8_t gw_plan_check(uint16_t *bad_step) {
  for (uint16_t i = 0; i < GW_PLAN_LEN; i++) {
    if (gw_plan_prim_at(i) > GW_PLAN_CODE_STAND || gw_plan_count_at(i) == 0) {
      if (bad_step) *bad_step = i;
      return GW_RUN_BAD_PLAN;
    }
  }
  return GW_RUN_OK;
}

static bool same_counts(const float *a, const float *b) {
  for (uint8_t j = 0; j < GW_NJ; j++) {
    if (gw_deg_to_counts(a[j]) != gw_deg_to_counts(b[j])) return false;
  }
  return true;
}

uint8_t gw_run_plan(GwRunnerIo &io, GwMover &mv) {
  if (gw_plan_check(0)) return GW_RUN_BAD_PLAN;
  float neutral[GW_NJ];
  gw_neutral_deg(neutral);
  uint16_t counts[GW_NJ];
  gw_pose_counts(neutral, counts);
  mv.reset(neutral, 0);
  io.wait_until(0);
  uint8_t err = io.write_pose(counts);
  if (err) return err;
  for (uint16_t i = 0; i < GW_PLAN_LEN; i++) {
    const uint8_t prim = gw_plan_prim_at(i);
    const uint16_t count = gw_plan_count_at(i);
    io.log_step((uint16_t)(i + 1), GW_PLAN_LEN, prim, count);
    for (uint16_t c = 0; c < count; c++) {
      err = gw_gait_call(io, mv, prim);
      if (err) return err;
    }
  }
  // Stand still in neutral: every gait of a valid profile ends there already, then this is a no-op.
  if (!same_counts(mv.pose(), neutral)) {
    err = gw_gait_call(io, mv, GW_GAIT_STAND);
    if (err) return err;
  }
  return GW_RUN_OK;
}
