// gridwalk firmware: the one place that reads the generated robot tables (gw_profile.h, from
// `gridwalk robot export`). Everything else uses these accessors, so no robot number is typed in C.
#ifndef GW_ROBOT_H
#define GW_ROBOT_H

#include <stdint.h>

#include "gw_profile.h"
#include "gw_pca9685.h"

#if defined(__AVR__)
static inline uint8_t gwr_read_u8(const uint8_t *p) { return GW_READ_U8(p); }
static inline uint16_t gwr_read_u16(const uint16_t *p) { return GW_READ_U16(p); }
#define GWR_PRIM_NAME(code) ((const __FlashStringHelper *)gw_prim_name(code))
#else
static inline uint8_t gwr_read_u8(const uint8_t *p) { return GW_READ_U8(p); }
static inline uint16_t gwr_read_u16(const uint16_t *p) { return GW_READ_U16(p); }
#define GWR_PRIM_NAME(code) (gw_prim_name(code))
#endif

// --- geometry ---
#define GWR_SEGMENT_MM GW_SEGMENT_MM
#define GWR_L0_MM GW_L0_MM
#define GWR_TOE_OUT_MM GW_TOE_OUT_MM
#define GWR_HEIGHT0_MM GW_HEIGHT0_MM
#define GWR_GAMMA0_RAD GW_GAMMA0_RAD
#define GWR_ALPHA0_RAD GW_ALPHA0_RAD
#define GWR_BETA0_RAD GW_BETA0_RAD
#define GWR_LEG_LENGTH_MAX_MM GW_LEG_LENGTH_MAX_MM
static inline bool gwr_leg_is_front(uint8_t leg) { return GW_READ_U8(&gw_leg_is_front[leg]) != 0; }
static inline bool gwr_leg_is_left(uint8_t leg) { return GW_READ_U8(&gw_leg_is_left[leg]) != 0; }

// --- servos and PWM ---
static inline uint8_t gwr_channel(uint8_t j) { return GW_READ_U8(&gw_servo_channel[j]); }
static inline int8_t gwr_sign(uint8_t j) { return GW_READ_I8(&gw_servo_sign[j]); }
static inline float gwr_neutral_deg(uint8_t j) { return GW_READ_F32(&gw_servo_neutral_deg[j]); }
static inline float gwr_trim_deg(uint8_t j) { return GW_READ_F32(&gw_servo_trim_deg[j]); }
static inline float gwr_min_deg(uint8_t j) { return GW_READ_F32(&gw_servo_min_deg[j]); }
static inline float gwr_max_deg(uint8_t j) { return GW_READ_F32(&gw_servo_max_deg[j]); }
#define GWR_COUNT_0DEG GW_PWM_COUNT_0DEG
#define GWR_COUNT_180DEG GW_PWM_COUNT_180DEG
#define GWR_I2C_ADDRESS GW_PCA9685_ADDR
// The PCA9685's oscillator: the profile's [pwm].oscillator_hz (datasheet 25 MHz, or a measured value).
#ifndef GW_PCA9685_OSC_HZ
#error "gw_profile.h has no GW_PCA9685_OSC_HZ: regenerate it with `gridwalk robot export`"
#endif
// The prescale is computed (and checked as a whole) in Python from the profile; here only its range.
static_assert(GW_PCA9685_PRESCALE >= 3 && GW_PCA9685_PRESCALE <= 255, "gw_profile.h: PCA9685 prescale outside 3..255");
#ifndef GW_SPEED_LIMIT_DEG_S
#error "gw_profile.h has no GW_SPEED_LIMIT_DEG_S: regenerate it with `gridwalk robot export`"
#endif
#define GWR_TICK_MS GW_TICK_MS

// --- gaits: codes 0..GWR_PRIM_COUNT-1 are the primitives, GWR_GAIT_STAND the neutral stand ---
#define GWR_PRIM_COUNT GW_GAIT_STAND
#define GWR_GAIT_STAND GW_GAIT_STAND
static inline uint8_t gwr_gait_moves(uint8_t g) { return g < GW_GAIT_COUNT ? (uint8_t)GW_READ_U16(&gw_gait_moves[g]) : 0; }
static inline uint16_t gwr_gait_move(uint8_t g, uint8_t m, float off[3][4]) {
  const uint16_t i = (uint16_t)(GW_READ_U16(&gw_gait_first[g]) + m);
  for (uint8_t r = 0; r < 3; r++)
    for (uint8_t l = 0; l < 4; l++) off[r][l] = GW_READ_F32(&gw_move_feet[i][r][l]);
  return GW_READ_U16(&gw_move_ms[i]);
}

#endif
