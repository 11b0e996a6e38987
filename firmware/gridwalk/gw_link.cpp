// gridwalk firmware: the link's frames. See gw_link.h.
#include "gw_size.h"  // first: the code-size options
#include "gw_link.h"

#include <string.h>

#include "gw_motion.h"
#include "gw_robot.h"
#include "gw_store.h"

static_assert(GWL_MAX_PAYLOAD + GWL_FRAME_OVERHEAD <= 64, "a frame must fit the UNO's serial receive buffer");

uint8_t GwlParser::check() {
  // Called when buf_ starts with SOF. Drops a frame that cannot be right by its SOF byte only and
  // rescans from the next SOF, so a frame that follows a damaged one is still found.
  for (;;) {
    if (n_ < 2) return GWL_HELD;
    const uint8_t L = buf_[1];
    bool bad_frame = L > GWL_MAX_PAYLOAD;
    if (!bad_frame) {
      const uint8_t need = (uint8_t)(L + GWL_FRAME_OVERHEAD);
      if (n_ < need) return GWL_HELD;  // (a damaged length that waits too long: the 100 ms stall resets it)
      const uint16_t crc = gwl_crc16(buf_ + 1, (uint8_t)(L + 3), GWL_CRC_INIT);
      if (crc == (uint16_t)((buf_[need - 2] << 8) | buf_[need - 1])) {
        seq = buf_[2];
        type = buf_[3];
        len = L;
        memcpy(payload, buf_ + 4, L);
        memmove(buf_, buf_ + need, (uint8_t)(n_ - need));
        n_ = (uint8_t)(n_ - need);
        return GWL_FRAME;
      }
      bad_frame = true;
    }
    bad++;
    uint8_t k = 1;
    while (k < n_ && buf_[k] != GWL_SOF) k++;
    memmove(buf_, buf_ + k, (uint8_t)(n_ - k));
    n_ = (uint8_t)(n_ - k);
    if (n_ == 0) return GWL_HELD;
  }
}

uint8_t GwlParser::feed(uint8_t b) {
  if (n_ == 0 && b != GWL_SOF) return GWL_TEXT;
  buf_[n_++] = b;
  const uint8_t r = check();
  return r;
}

uint8_t gwl_encode(uint8_t *out, uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len) {
  out[0] = GWL_SOF;
  out[1] = len;
  out[2] = seq;
  out[3] = type;
  if (len) memcpy(out + 4, payload, len);
  const uint16_t crc = gwl_crc16(out + 1, (uint8_t)(len + 3), GWL_CRC_INIT);
  out[4 + len] = (uint8_t)(crc >> 8);
  out[5 + len] = (uint8_t)crc;
  return (uint8_t)(len + GWL_FRAME_OVERHEAD);
}

#ifndef GW_TABLES_HASH
#error "gw_profile.h has no GW_TABLES_HASH: regenerate it (gridwalk firmware build, or gridwalk robot export)"
#endif

// ---- tables hash: the order and widths here are mirrored by gridwalk/export/tables_hash.py. Only the host
// tests compute it (against GW_TABLES_HASH, which the UNO reports): the UNO's flash is kept for walking. ----
#if !defined(__AVR__)
// noinline: one copy of each in flash (the hash runs once per HELLO; size matters, speed does not)
static uint32_t __attribute__((noinline)) h_byte(uint32_t h, uint8_t b) { return (h ^ b) * 16777619UL; }
static uint32_t __attribute__((noinline)) h_u16(uint32_t h, uint16_t v) { return h_byte(h_byte(h, (uint8_t)v), (uint8_t)(v >> 8)); }
static uint32_t __attribute__((noinline)) h_u32(uint32_t h, uint32_t v) { return h_u16(h_u16(h, (uint16_t)v), (uint16_t)(v >> 16)); }
static uint32_t h_f32(uint32_t h, float f) {
  uint32_t v;
  memcpy(&v, &f, 4);
  return h_u32(h, v);
}

uint32_t gwl_tables_hash() {
  // The gait tables are read through gw_motion (whose translation unit holds them): naming them here would
  // put a second copy of the move table into flash.
  uint32_t h = 2166136261UL;
  const float geom[] = {GW_SEGMENT_MM, GW_HIP_OFFSET_MM, GW_TOE_OUT_MM, GW_L0_MM, GW_HEIGHT0_MM,
                        GW_LEG_LENGTH_MAX_MM, GW_ALPHA0_RAD, GW_BETA0_RAD, GW_GAMMA0_RAD};
  for (uint8_t i = 0; i < sizeof(geom) / sizeof(geom[0]); i++) h = h_f32(h, geom[i]);
  for (uint8_t l = 0; l < GW_N_LEGS; l++) h = h_byte(h_byte(h, GW_READ_U8(&gw_leg_is_front[l])), GW_READ_U8(&gw_leg_is_left[l]));
  for (uint8_t j = 0; j < GW_N_JOINTS; j++) {
    h = h_byte(h, GW_READ_U8(&gw_servo_channel[j]));
    h = h_byte(h, (uint8_t)GW_READ_I8(&gw_servo_sign[j]));
    h = h_f32(h, GW_READ_F32(&gw_servo_neutral_deg[j]));
    h = h_f32(h, GW_READ_F32(&gw_servo_trim_deg[j]));
    h = h_f32(h, GW_READ_F32(&gw_servo_min_deg[j]));
    h = h_f32(h, GW_READ_F32(&gw_servo_max_deg[j]));
  }
  h = h_u16(h, GW_PWM_COUNT_0DEG);
  h = h_u16(h, GW_PWM_COUNT_180DEG);
  h = h_u16(h, GW_TICK_MS);
  h = h_byte(h, GW_GAIT_COUNT);
  for (uint8_t g = 0; g < GW_GAIT_COUNT; g++) {
    const uint8_t nm = gw_gait_len(g);
    h = h_byte(h, nm);
    for (uint8_t m = 0; m < nm; m++) {
      GwFeet off;
      h = h_u16(h, gw_gait_get_move(g, m, off));
      for (uint8_t r = 0; r < 3; r++)
        for (uint8_t l = 0; l < 4; l++) h = h_f32(h, off[r][l]);
    }
  }
  return h;
}
#endif
