// gridwalk firmware: the motion core (IK, servo mapping, gait moves, interpolated moves).
// Plain C++ (no Arduino, no AVR registers): the same file is compiled by avr-g++ for the UNO and by
// the host g++ for the golden-vector tests. Every robot number comes from the generated gw_profile.h
// (through gw_robot.h); none is typed here.
#ifndef GW_MOTION_H
#define GW_MOTION_H

#include <stdint.h>

#define GW_NJ 12  // servos, joint order j = 3 * leg + joint

// Wrap-safe millisecond arithmetic: correct across millis() overflow (every 49.7 days) as long as
// the interval is below 2^31 ms.
static inline uint32_t gw_elapsed(uint32_t now, uint32_t since) { return (uint32_t)(now - since); }
static inline bool gw_reached(uint32_t now, uint32_t since, uint32_t rel) {
  return (int32_t)(gw_elapsed(now, since) - rel) >= 0;
}

// Feet offsets from the neutral stance, mm: off[row][leg], rows x forward, y left, z up.
typedef float GwFeet[3][4];

// IK of feet offsets -> servo degrees in joint order (paper equations, then
// deg = neutral + sign * (theta - theta0) + trim, clipped to the servo limits).
void gw_ik_deg(const GwFeet off, float deg[GW_NJ]);
// Servo degrees -> PCA9685 counts: floor(c0 + (c180 - c0) * deg / 180 + 0.5).
uint16_t gw_deg_to_counts(float deg);
void gw_pose_counts(const float deg[GW_NJ], uint16_t counts[GW_NJ]);
// PCA9685 counts -> servo degrees (a pose read back or held), the inverse of gw_deg_to_counts up to rounding.
float gw_counts_to_deg(uint16_t counts);
// The neutral (stand) pose in servo degrees.
void gw_neutral_deg(float deg[GW_NJ]);

// The line mode's one-servo jog (trimming): joint j at its neutral degrees + trim + a jog in tenths of a degree.
enum { GW_JOG_OK = 0, GW_JOG_CLAMPED = 1, GW_JOG_OUTSIDE = 2 };
// GW_JOG_OUTSIDE if trim + jog leaves the profile's trim range (gw_jog_allowed, copied to `allowed`: low, high;
// *tenths unchanged); else *tenths is clamped to the servo limits (gw_jog_limits; GW_JOG_CLAMPED if it had to
// be). The bounds are computed in Python (RobotProfile.jog_bounds_tenths), so the host's check and this agree.
uint8_t gw_jog_limit(uint8_t j, int16_t *tenths, int16_t allowed[2]);
// The neutral pose with the jog offsets (tenths of a degree, joint order; each within gw_jog_limit).
void gw_jog_pose(const int16_t jog[GW_NJ], float deg[GW_NJ]);

// Gait tables of the profile, by primitive code.
uint8_t gw_gait_len(uint8_t prim);
// Feet offsets of move m of the gait and its time in ms.
uint16_t gw_gait_get_move(uint8_t prim, uint8_t m, GwFeet off);

// What the motion core needs from the board: a clock, the servo output and the log.
class GwPlatform {
 public:
  // Return once the plan clock (ms since the plan started) has reached t_rel.
  virtual void wait_until(uint32_t t_rel) = 0;
  // Write one pose (counts in joint order) to the servos; 0 = ok, else an error code (a board returns its
  // stop code instead of writing when a stop was asked for).
  virtual uint8_t write_pose(const uint16_t counts[GW_NJ]) = 0;
};

// Rate limiter: the shortest time (ms, whole ticks) in which every servo goes from `from` to `to` within
// the profile's speed limit; `T` itself when that is already enough (0.5 % slack for float rounding, so a
// table Python lengthened to the limit is played exactly as written).
uint16_t gw_limited_ms(const float from[GW_NJ], const float to[GW_NJ], uint16_t T);

// Interpolating mover: remembers the pose it reached and the plan time at which it did.
class GwMover {
 public:
  void reset(const float deg[GW_NJ], uint32_t t_rel);
  // Move to `target` in T ms (lengthened by gw_limited_ms if a servo would go faster than the limit):
  // n = max(1, round(T / tick)) ticks, tick k = 1..n writes prev + (target - prev) * k / n at
  // t0 + round(k * T / n). Returns 0 or the first write error (a stop, or a bus failure): then the pose
  // reached is the last one written, and nothing more is written.
  uint8_t move(GwPlatform &p, const float target[GW_NJ], uint16_t T);
  const float *pose() const { return prev_; }
  uint32_t time() const { return t_; }

 private:
  float prev_[GW_NJ];
  uint32_t t_;
};

// One call of the gait of primitive `prim`, move after move.
uint8_t gw_gait_call(GwPlatform &p, GwMover &mv, uint8_t prim);

#endif
