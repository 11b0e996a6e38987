// gridwalk firmware: the one place that reads the generated robot tables (gw_profile.h, from
// `gridwalk robot export`). Everything else uses these accessors, so no robot number is typed in C.
#ifndef GW_ROBOT_H
#define GW_ROBOT_H

#include <stdint.h>

#include "gw_profile.h"
#include "gw_pca9685.h"

#if defined(__AVR__)
#include <avr/pgmspace.h>
static inline uint8_t gwr_read_u8(const uint8_t *p) { return pgm_read_byte(p); }
static inline int8_t gwr_read_i8(const int8_t *p) { return (int8_t)pgm_read_byte(p); }
static inline uint16_t gwr_read_u16(const uint16_t *p) { return pgm_read_word(p); }
static inline float gwr_read_f(const float *p) { return pgm_read_float(p); }
#define GWR_PRIM_NAME(code) ((const __FlashStringHelper *)gwr_prim_name_p(code))
#else
static inline uint8_t gwr_read_u8(const uint8_t *p) { return *p; }
static inline int8_t gwr_read_i8(const int8_t *p) { return *p; }
static inline uint16_t gwr_read_u16(const uint16_t *p) { return *p; }
static inline float gwr_read_f(const float *p) { return *p; }
#define GWR_PRIM_NAME(code) (gwr_prim_name_p(code))
#endif

// --- geometry ---
#define GWR_SEGMENT_MM STUB_SEGMENT_MM
#define GWR_L0_MM STUB_L0_MM
#define GWR_TOE_OUT_MM STUB_TOE_OUT_MM
#define GWR_HEIGHT0_MM STUB_HEIGHT0_MM
#define GWR_GAMMA0_RAD STUB_GAMMA0_RAD
#define GWR_ALPHA0_RAD STUB_ALPHA0_RAD
#define GWR_BETA0_RAD STUB_BETA0_RAD
#define GWR_LEG_LENGTH_MAX_MM STUB_LEG_LENGTH_MAX_MM
static inline bool gwr_leg_is_front(uint8_t leg) { return leg == 0 || leg == 2; }
static inline bool gwr_leg_is_left(uint8_t leg) { return leg < 2; }

// --- servos and PWM ---
static inline uint8_t gwr_channel(uint8_t j) { return gwr_read_u8(&stub_channel[j]); }
static inline int8_t gwr_sign(uint8_t j) { return gwr_read_i8(&stub_sign[j]); }
static inline float gwr_neutral_deg(uint8_t j) { return gwr_read_f(&stub_neutral_deg[j]); }
static inline float gwr_trim_deg(uint8_t j) { return gwr_read_f(&stub_trim_deg[j]); }
static inline float gwr_min_deg(uint8_t j) { return gwr_read_f(&stub_min_deg[j]); }
static inline float gwr_max_deg(uint8_t j) { return gwr_read_f(&stub_max_deg[j]); }
#define GWR_COUNT_0DEG STUB_COUNT_0DEG
#define GWR_COUNT_180DEG STUB_COUNT_180DEG
#define GWR_I2C_ADDRESS STUB_I2C_ADDRESS
#define GWR_PCA_PRESCALE GW_PCA_PRESCALE_FOR(25000000UL, STUB_PWM_HZ)
#define GWR_TICK_MS STUB_TICK_MS

// --- gaits: codes 0..GWR_PRIM_COUNT-1 are the primitives, GWR_GAIT_STAND the neutral stand ---
#define GWR_PRIM_COUNT (STUB_GAIT_COUNT - 1)
#define GWR_GAIT_STAND (STUB_GAIT_COUNT - 1)
static inline uint8_t gwr_gait_moves(uint8_t g) { return g < STUB_GAIT_COUNT ? gwr_read_u8(&stub_gait_moves[g]) : 0; }
static inline uint16_t gwr_gait_move(uint8_t g, uint8_t m, float off[3][4]) {
  const uint16_t i = (uint16_t)(gwr_read_u16(&stub_gait_first[g]) + m);
  for (uint8_t r = 0; r < 3; r++)
    for (uint8_t l = 0; l < 4; l++) off[r][l] = gwr_read_f(&stub_move_feet[i][r][l]);
  return gwr_read_u16(&stub_move_ms[i]);
}
static inline const char *gwr_prim_name_p(uint8_t g) { return g < STUB_GAIT_COUNT ? stub_names[g] : "?"; }

#endif
