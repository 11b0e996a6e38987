// gridwalk firmware: the EEPROM store. See gw_store.h; the layout is in docs/protocol.md.
#include "gw_size.h"  // first: the code-size options
#include "gw_store.h"

#include "dataArray.h"
#include "gw_robot.h"
#include "gw_runner.h"

#if defined(__AVR__)
#include <avr/eeprom.h>
static inline uint8_t ee_rd(uint16_t a) { return eeprom_read_byte((const uint8_t *)a); }
static inline void ee_wr(uint16_t a, uint8_t v) { eeprom_update_byte((uint8_t *)a, v); }  // only if it differs
#else
uint8_t gws_host_eeprom[GWL_EE_SIZE];
static inline uint8_t ee_rd(uint16_t a) { return gws_host_eeprom[a]; }
static inline void ee_wr(uint16_t a, uint8_t v) { gws_host_eeprom[a] = v; }
#endif

static_assert(GWL_EE_SLOT1_ADDR + GWL_EE_SLOT_BYTES <= GWL_EE_SIZE, "EEPROM layout");
static_assert(GW_GAIT_STAND < (1 << (16 - GWL_COUNT_BITS)), "step codes do not fit a step word");

uint16_t gwl_crc16_byte(uint16_t crc, uint8_t b) {
  crc ^= (uint16_t)b << 8;
  for (uint8_t i = 0; i < 8; i++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ GWL_CRC_POLY) : (uint16_t)(crc << 1);
  return crc;
}

uint16_t gwl_crc16(const uint8_t *p, uint8_t n, uint16_t crc) {
  while (n--) crc = gwl_crc16_byte(crc, *p++);
  return crc;
}

static uint16_t ee_rd16(uint16_t a) { return (uint16_t)(ee_rd(a) | ((uint16_t)ee_rd(a + 1) << 8)); }

static uint16_t crc_step(uint16_t crc, uint8_t prim, uint16_t count) {
  crc = gwl_crc16_byte(crc, prim);
  crc = gwl_crc16_byte(crc, (uint8_t)count);
  return gwl_crc16_byte(crc, (uint8_t)(count >> 8));
}

// ---- slots ----
static const uint16_t kSlot[2] = {GWL_EE_SLOT0_ADDR, GWL_EE_SLOT1_ADDR};
#define H_MAGIC 0
#define H_LAYOUT 1
#define H_GEN 2
#define H_N 4
#define H_CRC 6
#define H_ID 8
#define H_CALLS 12
#define H_HCRC 14

static GwPlanInfo plan;
static int8_t active = -1;  // EEPROM slot of the active plan, -1: the compiled-in plan
static uint8_t active_gen;
static GwProgress prog;
static uint8_t ring_seq;     // seq of the newest progress record
static bool ring_any;

static uint16_t word_at(int8_t slot, uint16_t i) { return ee_rd16((uint16_t)(kSlot[slot] + GWL_EE_SLOT_HEADER_BYTES + 2 * i)); }

// 0 if the steps of `slot` (n of them) are walkable; *crc and *calls get their CRC and call total.
static uint8_t scan_steps(int8_t slot, uint16_t n, uint16_t *crc, uint32_t *calls, uint16_t *bad) {
  uint16_t c = 0xFFFF;
  uint32_t total = 0;
  for (uint16_t i = 0; i < n; i++) {
    const uint16_t w = word_at(slot, i);
    const uint8_t prim = (uint8_t)(w >> GWL_COUNT_BITS);
    const uint16_t count = (uint16_t)(w & GWL_MAX_COUNT);
    c = crc_step(c, prim, count);
    total += count;
    if (prim > GW_GAIT_STAND || count == 0) {  // a primitive, or a stand step (GW_PLAN_CODE_STAND)
      if (bad) *bad = i;
      return GWL_NACK_BAD_STEP;
    }
  }
  *crc = c;
  *calls = total;
  return total > GWL_MAX_CALLS ? GWL_NACK_TOO_LONG : 0;
}

static bool slot_header_ok(int8_t s) {
  uint8_t h[GWL_EE_SLOT_HEADER_BYTES];
  for (uint8_t i = 0; i < GWL_EE_SLOT_HEADER_BYTES; i++) h[i] = ee_rd((uint16_t)(kSlot[s] + i));
  if (h[H_MAGIC] != GWL_EE_SLOT_MAGIC || h[H_LAYOUT] != GWL_EE_LAYOUT_VERSION) return false;
  const uint16_t hc = (uint16_t)(h[H_HCRC] | (h[H_HCRC + 1] << 8));
  if (gwl_crc16(h, H_HCRC, 0xFFFF) != hc) return false;
  const uint16_t n = (uint16_t)(h[H_N] | (h[H_N + 1] << 8));
  if (n == 0 || n > GWL_EE_MAX_STEPS) return false;
  uint16_t crc;
  uint32_t calls;
  if (scan_steps(s, n, &crc, &calls, 0)) return false;
  return crc == (uint16_t)(h[H_CRC] | (h[H_CRC + 1] << 8)) && calls == (uint16_t)(h[H_CALLS] | (h[H_CALLS + 1] << 8));
}

static void load_slot(int8_t s) {
  const uint16_t a = kSlot[s];
  active = s;
  active_gen = ee_rd(a + H_GEN);
  plan.source = GWL_SRC_EEPROM;
  plan.n_steps = ee_rd16(a + H_N);
  plan.crc = ee_rd16(a + H_CRC);
  plan.plan_id = (uint32_t)ee_rd16(a + H_ID) | ((uint32_t)ee_rd16(a + H_ID + 2) << 16);
  plan.total_calls = ee_rd16(a + H_CALLS);
}

// ---- progress ring ----
#define R_SEQ 0
#define R_POS 1
#define R_RUN 3
#define R_PLAN 5
#define R_CRC 8

static uint16_t rec_addr(uint8_t seq) { return (uint16_t)(GWL_EE_RING_ADDR + (seq % GWL_EE_RING_RECORDS) * GWL_EE_RECORD_BYTES); }

static bool rec_read(uint8_t idx, uint8_t r[GWL_EE_RECORD_BYTES]) {
  const uint16_t a = (uint16_t)(GWL_EE_RING_ADDR + idx * GWL_EE_RECORD_BYTES);
  for (uint8_t i = 0; i < GWL_EE_RECORD_BYTES; i++) r[i] = ee_rd((uint16_t)(a + i));
  return gwl_crc16(r, R_CRC, 0xFFFF) == (uint16_t)(r[R_CRC] | (r[R_CRC + 1] << 8));
}

static void ring_scan() {
  // Records are written in seq order, one ring position after the other: the newest valid one is the record
  // whose successor position does not hold seq + 1 (a record cut by a reset fails its CRC and does not count).
  ring_any = false;
  prog.pos = GWL_NOT_STARTED;
  prog.run_id = 0;
  uint8_t r[GWL_EE_RECORD_BYTES], q[GWL_EE_RECORD_BYTES];
  for (uint8_t i = 0; i < GWL_EE_RING_RECORDS; i++) {
    if (!rec_read(i, r) || r[R_SEQ] % GWL_EE_RING_RECORDS != i) continue;
    const uint8_t next = (uint8_t)(r[R_SEQ] + 1);
    if (rec_read(next % GWL_EE_RING_RECORDS, q) && q[R_SEQ] == next) continue;
    ring_any = true;
    ring_seq = r[R_SEQ];
    if ((uint16_t)(r[R_PLAN] | (r[R_PLAN + 1] << 8)) == plan.crc) {
      prog.pos = (uint16_t)(r[R_POS] | (r[R_POS + 1] << 8));
      prog.run_id = (uint16_t)(r[R_RUN] | (r[R_RUN + 1] << 8));
      if (prog.pos != GWL_NOT_STARTED && prog.pos > plan.total_calls) prog.pos = GWL_NOT_STARTED;
    }
    return;
  }
}

void gws_save(uint16_t pos, uint16_t run_id) {
  const uint8_t seq = ring_any ? (uint8_t)(ring_seq + 1) : 0;
  uint8_t r[GWL_EE_RECORD_BYTES];
  r[R_SEQ] = seq;
  r[R_POS] = (uint8_t)pos;
  r[R_POS + 1] = (uint8_t)(pos >> 8);
  r[R_RUN] = (uint8_t)run_id;
  r[R_RUN + 1] = (uint8_t)(run_id >> 8);
  r[R_PLAN] = (uint8_t)plan.crc;
  r[R_PLAN + 1] = (uint8_t)(plan.crc >> 8);
  r[7] = 0;
  const uint16_t c = gwl_crc16(r, R_CRC, 0xFFFF);
  r[R_CRC] = (uint8_t)c;
  r[R_CRC + 1] = (uint8_t)(c >> 8);
  const uint16_t a = rec_addr(seq);
  ee_wr((uint16_t)(a + R_CRC), (uint8_t)~r[R_CRC]);  // invalid while it is being written
  for (uint8_t i = 0; i < GWL_EE_RECORD_BYTES; i++) ee_wr((uint16_t)(a + i), r[i]);
  ring_any = true;
  ring_seq = seq;
  prog.pos = pos;
  prog.run_id = run_id;
}

// ---- the compiled-in plan ----
static uint8_t load_flash() {
  active = -1;
  plan.source = GWL_SRC_FLASH;
  plan.n_steps = gw_plan_len();
  plan.plan_id = 0;
  uint16_t c = 0xFFFF;
  uint32_t total = 0;
  for (uint16_t i = 0; i < plan.n_steps; i++) {
    c = crc_step(c, gw_plan_prim_at(i), gw_plan_count_at(i));
    total += gw_plan_count_at(i);
  }
  plan.crc = c;
  plan.total_calls = (uint16_t)(total > GWL_MAX_CALLS ? GWL_MAX_CALLS : total);
  if (gw_plan_check(0)) return GWL_NACK_BAD_STEP;
  return total > GWL_MAX_CALLS ? GWL_NACK_TOO_LONG : 0;
}

uint8_t gws_begin() {
  const uint8_t err = load_flash();
  const bool ok0 = slot_header_ok(0), ok1 = slot_header_ok(1);
  if (ok0 && ok1) {
    const int8_t d = (int8_t)(ee_rd(kSlot[1] + H_GEN) - ee_rd(kSlot[0] + H_GEN));
    load_slot(d > 0 ? 1 : 0);
  } else if (ok0) {
    load_slot(0);
  } else if (ok1) {
    load_slot(1);
  }
  ring_scan();
  return active >= 0 ? 0 : err;
}

const GwPlanInfo &gws_plan() { return plan; }
const GwProgress &gws_progress() { return prog; }

uint8_t gws_prim(uint16_t i) {
  if (active < 0) return gw_plan_prim_at(i);
  return i < plan.n_steps ? (uint8_t)(word_at(active, i) >> GWL_COUNT_BITS) : 0xFF;
}

uint16_t gws_count(uint16_t i) {
  if (active < 0) return gw_plan_count_at(i);
  return i < plan.n_steps ? (uint16_t)(word_at(active, i) & GWL_MAX_COUNT) : 0;
}

// ---- upload ----
static struct {
  bool on;
  int8_t slot;
  uint16_t n, crc, next;
  uint32_t id;
} up;

bool gws_uploading() { return up.on; }
void gws_upload_cancel() { up.on = false; }

uint8_t gws_upload_begin(uint32_t plan_id, uint16_t n_steps, uint16_t crc) {
  up.on = false;
  if (n_steps == 0 || n_steps > GWL_EE_MAX_STEPS) return GWL_NACK_TOO_LONG;
  up.slot = active == 0 ? 1 : 0;
  ee_wr(kSlot[up.slot] + H_MAGIC, 0);  // the slot being written is never taken for a plan
  up.n = n_steps;
  up.crc = crc;
  up.id = plan_id;
  up.next = 0;
  up.on = true;
  return 0;
}

uint8_t gws_upload_chunk(uint16_t offset, const uint8_t *w, uint8_t k, uint16_t *detail) {
  if (!up.on) return GWL_NACK_NO_UPLOAD;
  *detail = up.next;
  if (offset > up.next || (uint32_t)offset + k > up.n) return GWL_NACK_ORDER;
  const uint16_t base = (uint16_t)(kSlot[up.slot] + GWL_EE_SLOT_HEADER_BYTES);
  for (uint8_t i = 0; i < k; i++) {
    const uint16_t a = (uint16_t)(base + 2 * (offset + i));
    ee_wr(a, w[2 * i]);
    ee_wr((uint16_t)(a + 1), w[2 * i + 1]);
  }
  if ((uint16_t)(offset + k) > up.next) up.next = (uint16_t)(offset + k);
  *detail = up.next;
  return 0;
}

uint8_t gws_upload_end(uint16_t *detail) {
  if (!up.on) return GWL_NACK_NO_UPLOAD;
  *detail = up.next;
  if (up.next != up.n) return GWL_NACK_ORDER;
  up.on = false;
  uint16_t crc = 0;
  uint32_t calls = 0;
  const uint8_t err = scan_steps(up.slot, up.n, &crc, &calls, detail);
  if (err) return err;
  if (crc != up.crc) return GWL_NACK_PLAN_CRC;
  uint8_t h[GWL_EE_SLOT_HEADER_BYTES];
  h[H_MAGIC] = GWL_EE_SLOT_MAGIC;
  h[H_LAYOUT] = GWL_EE_LAYOUT_VERSION;
  h[H_GEN] = (uint8_t)(active >= 0 ? active_gen + 1 : 1);
  h[3] = 0;
  h[H_N] = (uint8_t)up.n;
  h[H_N + 1] = (uint8_t)(up.n >> 8);
  h[H_CRC] = (uint8_t)crc;
  h[H_CRC + 1] = (uint8_t)(crc >> 8);
  for (uint8_t i = 0; i < 4; i++) h[H_ID + i] = (uint8_t)(up.id >> (8 * i));
  h[H_CALLS] = (uint8_t)calls;
  h[H_CALLS + 1] = (uint8_t)(calls >> 8);
  const uint16_t hc = gwl_crc16(h, H_HCRC, 0xFFFF);
  h[H_HCRC] = (uint8_t)hc;
  h[H_HCRC + 1] = (uint8_t)(hc >> 8);
  // The magic byte goes last: until it is written the slot is not a plan, so a reset here keeps the old one.
  for (uint8_t i = 1; i < GWL_EE_SLOT_HEADER_BYTES; i++) ee_wr((uint16_t)(kSlot[up.slot] + i), h[i]);
  ee_wr(kSlot[up.slot] + H_MAGIC, h[H_MAGIC]);
  if (!slot_header_ok(up.slot)) return GWL_NACK_EEPROM;
  load_slot(up.slot);
  gws_save(GWL_NOT_STARTED, 0);
  return 0;
}
