// gridwalk firmware: accessors of the generated robot tables (gw_profile.h, written by gridwalk). No robot
// number is typed in C: the scalars are used by their gw_profile.h names, the flash tables through these.
#ifndef GW_ROBOT_H
#define GW_ROBOT_H

#include <stdint.h>

#include "gw_profile.h"
#include "gw_pca9685.h"

static inline uint8_t gwr_read_u8(const uint8_t *p) { return GW_READ_U8(p); }
static inline uint16_t gwr_read_u16(const uint16_t *p) { return GW_READ_U16(p); }
#if defined(__AVR__)
#define GWR_PRIM_NAME(code) ((const __FlashStringHelper *)gw_prim_name(code))
#else
#define GWR_PRIM_NAME(code) (gw_prim_name(code))
#endif

static inline bool gwr_leg_is_front(uint8_t leg) { return GW_READ_U8(&gw_leg_is_front[leg]) != 0; }
static inline bool gwr_leg_is_left(uint8_t leg) { return GW_READ_U8(&gw_leg_is_left[leg]) != 0; }
static inline uint8_t gwr_channel(uint8_t j) { return GW_READ_U8(&gw_servo_channel[j]); }
static inline int8_t gwr_sign(uint8_t j) { return GW_READ_I8(&gw_servo_sign[j]); }
static inline float gwr_neutral_deg(uint8_t j) { return GW_READ_F32(&gw_servo_neutral_deg[j]); }
static inline float gwr_trim_deg(uint8_t j) { return GW_READ_F32(&gw_servo_trim_deg[j]); }
static inline float gwr_min_deg(uint8_t j) { return GW_READ_F32(&gw_servo_min_deg[j]); }
static inline float gwr_max_deg(uint8_t j) { return GW_READ_F32(&gw_servo_max_deg[j]); }
// The name of joint j ("LF.alpha"), a flash address on AVR (print it as a __FlashStringHelper *).
#if defined(__AVR__)
#define GWR_SERVO_NAME(j) ((const __FlashStringHelper *)gw_servo_names[j])
#else
#define GWR_SERVO_NAME(j) (gw_servo_names[j])
#endif
// The jog bounds of joint j, tenths of a degree: k = 0 low, 1 high.
static inline int16_t gwr_jog_allowed(uint8_t j, uint8_t k) { return (int16_t)GW_READ_U16((const uint16_t *)&gw_jog_allowed[j][k]); }
static inline int16_t gwr_jog_limit(uint8_t j, uint8_t k) { return (int16_t)GW_READ_U16((const uint16_t *)&gw_jog_limits[j][k]); }
#ifndef GW_PCA9685_PRESCALE
#error "gw_profile.h has no GW_PCA9685_PRESCALE: regenerate it (gridwalk firmware build, or gridwalk robot export)"
#endif
// The prescale is computed and checked as a whole in Python (RobotProfile.pwm.prescale); here only its range.
static_assert(GW_PCA9685_PRESCALE >= 3 && GW_PCA9685_PRESCALE <= 255, "gw_profile.h: PCA9685 prescale outside 3..255");
#ifndef GW_SPEED_LIMIT_DEG_S
#error "gw_profile.h has no GW_SPEED_LIMIT_DEG_S: regenerate it (gridwalk firmware build, or gridwalk robot export)"
#endif

// --- gaits: codes 0..GW_PRIM_COUNT-1 are the primitives, GW_GAIT_STAND the neutral stand ---
static_assert(GW_GAIT_STAND == GW_PRIM_COUNT, "gw_profile.h: the stand gait must follow the primitives");
static inline uint8_t gwr_gait_moves(uint8_t g) { return g < GW_GAIT_COUNT ? (uint8_t)GW_READ_U16(&gw_gait_moves[g]) : 0; }
static inline uint16_t gwr_gait_move(uint8_t g, uint8_t m, float off[3][4]) {
  const uint16_t i = (uint16_t)(GW_READ_U16(&gw_gait_first[g]) + m);
  const uint8_t row = GW_READ_U8(&gw_move_row[i]);
  for (uint8_t r = 0; r < 3; r++)
    for (uint8_t l = 0; l < 4; l++) off[r][l] = (float)(int16_t)GW_READ_U16((const uint16_t *)&gw_move_feet[row][r][l]) * GW_FEET_UNIT_MM;
  return GW_READ_U16(&gw_move_ms[i]);
}

#endif
