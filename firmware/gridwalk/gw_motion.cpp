// gridwalk firmware: the motion core. See gw_motion.h.
#include "gw_size.h"  // first: the code-size options
#include "gw_motion.h"

#include <math.h>

#include "gw_robot.h"

static const float kRadToDeg = 57.29577951308232f;

static inline float clampf(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

// The IK for one leg (the profile's: paper or exact linkage, GW_IK_EXACT); false if the target is outside
// the workspace (the caller then keeps that leg neutral, as the Python side does; validated gaits never get
// there).
static bool leg_ik(uint8_t leg, float dx, float dy, float dz, float th[3]) {
  const bool left = gwr_leg_is_left(leg);
  const bool front = gwr_leg_is_front(leg);
  const float den = GW_HEIGHT0_MM - dz;
  if (!(den > 0.0f)) return false;
  const float lateral = left ? (GW_TOE_OUT_MM + dy) : (GW_TOE_OUT_MM - dy);
  const float psi = atanf(lateral / den);
  const float gamma = left ? psi - GW_GAMMA0_RAD : GW_GAMMA0_RAD - psi;
#if GW_IK_EXACT
  // The hip-pitch axis sits GW_HIP_OFFSET_MM from the roll axis along the rolled leg.
  const float A = sqrtf(lateral * lateral + den * den) - GW_HIP_OFFSET_MM;
#else
  const float A = GW_L0_MM - dz / cosf(psi);  // the paper's leg-length term
#endif
  if (!(A > 0.0f)) return false;
  const float L = sqrtf(A * A + dx * dx);
  if (!(L <= GW_LEG_LENGTH_MAX_MM)) return false;
  float c = L / (2.0f * GW_SEGMENT_MM);
  if (c > 1.0f) c = 1.0f;
  const float beta = 2.0f * acosf(c);
  const float swing = asinf(dx / L);
  th[0] = front ? beta * 0.5f - swing : beta * 0.5f + swing;
  th[1] = beta;
  th[2] = gamma;
  return true;
}

void gw_ik_deg(const GwFeet off, float deg[GW_NJ]) {
  const float theta0[3] = {GW_ALPHA0_RAD, GW_BETA0_RAD, 0.0f};
  for (uint8_t leg = 0; leg < 4; leg++) {
    float th[3];
    bool ok = leg_ik(leg, off[0][leg], off[1][leg], off[2][leg], th);
    float d[3];
    for (uint8_t k = 0; ok && k < 3; k++) {
      const uint8_t j = (uint8_t)(3 * leg + k);
      d[k] = gwr_neutral_deg(j) + (float)gwr_sign(j) * (th[k] - theta0[k]) * kRadToDeg + gwr_trim_deg(j);
      if (!(d[k] >= gwr_min_deg(j) && d[k] <= gwr_max_deg(j))) ok = false;
    }
    // A target outside the workspace or the servo limits is refused, never clamped: that leg stays
    // neutral, exactly as the Python side does (validated gaits never get here).
    for (uint8_t k = 0; k < 3; k++) {
      const uint8_t j = (uint8_t)(3 * leg + k);
      deg[j] = ok ? d[k] : clampf(gwr_neutral_deg(j) + gwr_trim_deg(j), gwr_min_deg(j), gwr_max_deg(j));
    }
  }
}

uint16_t gw_deg_to_counts(float deg) {
  const float x = (float)GW_PWM_COUNT_0DEG + (float)(GW_PWM_COUNT_180DEG - GW_PWM_COUNT_0DEG) * deg / 180.0f;
  const float r = floorf(x + 0.5f);
  if (r <= 0.0f) return 0;
  if (r >= 4095.0f) return 4095;
  return (uint16_t)r;
}

float gw_counts_to_deg(uint16_t c) {
  return (float)((int16_t)c - GW_PWM_COUNT_0DEG) * 180.0f / (float)(GW_PWM_COUNT_180DEG - GW_PWM_COUNT_0DEG);
}

void gw_pose_counts(const float deg[GW_NJ], uint16_t counts[GW_NJ]) {
  for (uint8_t j = 0; j < GW_NJ; j++) counts[j] = gw_deg_to_counts(deg[j]);
}

void gw_neutral_deg(float deg[GW_NJ]) {
  // theta = theta0 for every joint: deg = neutral + trim, within the limits.
  for (uint8_t j = 0; j < GW_NJ; j++) deg[j] = clampf(gwr_neutral_deg(j) + gwr_trim_deg(j), gwr_min_deg(j), gwr_max_deg(j));
}

uint8_t gw_jog_limit(uint8_t j, int16_t *tenths, int16_t allowed[2]) {
  const int16_t t = *tenths;
  allowed[0] = gwr_jog_allowed(j, 0);
  allowed[1] = gwr_jog_allowed(j, 1);
  // refused, not clamped: a trim outside its range would be refused by the profile later
  if (t < allowed[0] || t > allowed[1]) return GW_JOG_OUTSIDE;
  const int16_t lo = gwr_jog_limit(j, 0), hi = gwr_jog_limit(j, 1);
  if (t >= lo && t <= hi) return GW_JOG_OK;
  *tenths = t < lo ? lo : hi;
  return GW_JOG_CLAMPED;
}

void gw_jog_pose(const int16_t jog[GW_NJ], float deg[GW_NJ]) {
  gw_neutral_deg(deg);
  for (uint8_t j = 0; j < GW_NJ; j++) deg[j] += (float)jog[j] * 0.1f;
}

uint8_t gw_gait_len(uint8_t prim) { return gwr_gait_moves(prim); }

uint16_t gw_gait_get_move(uint8_t prim, uint8_t m, GwFeet off) { return gwr_gait_move(prim, m, off); }

void GwMover::reset(const float deg[GW_NJ], uint32_t t_rel) {
  for (uint8_t j = 0; j < GW_NJ; j++) prev_[j] = deg[j];
  t_ = t_rel;
}

uint16_t gw_limited_ms(const float from[GW_NJ], const float to[GW_NJ], uint16_t T) {
  float step = 0.0f;
  for (uint8_t j = 0; j < GW_NJ; j++) {
    const float d = fabsf(to[j] - from[j]);
    if (d > step) step = d;
  }
  const float need = step * 1000.0f / GW_SPEED_LIMIT_DEG_S;  // ms
  if ((float)T * 1.005f >= need) return T;
  const float ticks = ceilf(need / (float)GW_TICK_MS);
  const float ms = ticks * (float)GW_TICK_MS;
  return ms > 60000.0f ? 60000 : (uint16_t)ms;
}

uint8_t GwMover::move(GwPlatform &p, const float target[GW_NJ], uint16_t T) {
  // Belt and braces: the tables are already within the speed limit; a ramp from an unknown pose is not.
  T = gw_limited_ms(prev_, target, T);
  // n = max(1, round(T / tick)), in integers (half up)
  uint16_t n = (uint16_t)(((uint32_t)T + GW_TICK_MS / 2) / GW_TICK_MS);
  if (n < 1) n = 1;
  const uint32_t t0 = t_;
  float deg[GW_NJ];
  uint16_t counts[GW_NJ];
  for (uint16_t k = 1; k <= n; k++) {
    const float f = (float)k / (float)n;
    for (uint8_t j = 0; j < GW_NJ; j++) {
      deg[j] = (k == n) ? target[j] : prev_[j] + (target[j] - prev_[j]) * f;
    }
    gw_pose_counts(deg, counts);
    const uint32_t due = t0 + ((uint32_t)k * T + n / 2) / n;
    p.wait_until(due);
    const uint8_t err = p.write_pose(counts);
    if (err) {
      // Stopped (or the bus failed) before tick k was written: the pose held is tick k - 1's.
      const float f = (float)(k - 1) / (float)n;
      for (uint8_t j = 0; j < GW_NJ; j++) prev_[j] = prev_[j] + (target[j] - prev_[j]) * f;
      t_ = t0 + ((uint32_t)(k - 1) * T + n / 2) / n;
      return err;
    }
  }
  // The pose reached is remembered for the next move (the authors' firmware lost it).
  for (uint8_t j = 0; j < GW_NJ; j++) prev_[j] = target[j];
  t_ = t0 + T;
  return 0;
}

uint8_t gw_gait_call(GwPlatform &p, GwMover &mv, uint8_t prim) {
  const uint8_t nm = gw_gait_len(prim);
  for (uint8_t m = 0; m < nm; m++) {
    GwFeet off;
    const uint16_t T = gw_gait_get_move(prim, m, off);
    float target[GW_NJ];
    gw_ik_deg(off, target);
    const uint8_t err = mv.move(p, target, T);
    if (err) return err;
  }
  return 0;
}
