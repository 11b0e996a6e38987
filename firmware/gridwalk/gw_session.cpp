// gridwalk firmware: the robot's side of the link. See gw_session.h and docs/protocol.md.
#include "gw_size.h"  // first: the code-size options
#include "gw_session.h"

#include <Arduino.h>
#include <string.h>
#if defined(__AVR__)
#include <avr/sleep.h>
#endif

#include "gw_config.h"
#include "gw_link.h"
#include "gw_robot.h"
#include "gw_store.h"

uint32_t gw_plan_t0;

namespace {

class StorePlan : public GwPlanSource {
 public:
  uint16_t len() const { return gws_plan().n_steps; }
  uint8_t prim(uint16_t i) const { return gws_prim(i); }
  uint16_t count(uint16_t i) const { return gws_count(i); }
};

StorePlan plan;
GwRunnerIo *io;
GwMover *mv;
GwRunner runner;
uint8_t state;
uint16_t done_calls;  // calls of the active plan finished in this run
uint16_t run_id;
bool begun;           // runner.begin() done for the current stretch of walking
bool stop_req, pause_req;
bool auto_start;
uint32_t boot_ms;
uint16_t held[GW_NJ];  // the pose last written
bool have_held;
bool ramping;  // to_neutral() is moving the servos inside a command's handler: only stop and status now

uint8_t man_prim, man_back;
uint16_t man_left, man_n;
char man_cmd;  // the line command of the motion under way (state MOVING): f b l r, or j for a jog

// The one-servo jog (`j SERVO DEG`, for trimming): offsets of the neutral pose in tenths of a degree, in RAM
// only, so a reset drops them (the profile's trim_deg is their one home, written by `gridwalk robot trim`).
int16_t jog[GW_NJ];
bool jog_dirty;  // the offsets changed since the jog move under way began
bool jog_back;   // the move under way returns to neutral (a stop cancelled the jog): a stop now holds

GwlParser parser;
uint32_t last_byte_ms;
uint8_t out[GWL_MAX_PAYLOAD + GWL_FRAME_OVERHEAD];
uint8_t reply[GWL_MAX_PAYLOAD + GWL_FRAME_OVERHEAD];  // the last answer, sent again for a repeated frame
uint8_t reply_len, reply_seq, reply_type;
uint8_t event_seq;

char line[20];
uint8_t line_len;
bool line_bad;

void idle() {
#if defined(__AVR__)
  set_sleep_mode(SLEEP_MODE_IDLE);  // woken by the millis() timer or serial input
  sleep_mode();
#endif
}

// the step and call-in-step of call `done` (0-based over the plan)
void cursor(uint16_t done, uint16_t *step, uint16_t *call) {
  uint16_t s = 0;
  uint32_t acc = 0;
  const uint16_t n = plan.len();
  while (s < n && acc + plan.count(s) <= done) acc += plan.count(s++);
  *step = s;
  *call = (uint16_t)(s < n ? done - acc : 0);
}

void status_payload(uint8_t *p) {
  const GwPlanInfo &pl = gws_plan();
  uint16_t step, call;
  cursor(done_calls, &step, &call);
  p[0] = state;
  p[1] = pl.source;
  gwl_put16(p + 2, pl.crc);
  gwl_put32(p + 4, pl.plan_id);
  gwl_put16(p + 8, pl.n_steps);
  gwl_put16(p + 10, pl.total_calls);
  gwl_put16(p + 12, done_calls);
  gwl_put16(p + 14, step);
  gwl_put16(p + 16, call);
  gwl_put16(p + 18, run_id);
}

void send(uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len, bool is_reply) {
  const uint8_t n = gwl_encode(out, seq, type, payload, len);
  Serial.write(out, n);
  if (is_reply) {
    memcpy(reply, out, n);
    reply_len = n;
  }
}

bool framed;  // a host spoke frames since the last reset: only then do EVENT frames go out (a serial monitor
              // shows text only)

void event() {
  if (!framed) return;
  uint8_t p[GWL_STATUS_BYTES];
  status_payload(p);
  send(event_seq++, GWL_T_EVENT, p, sizeof p, false);
}

void ack_status(uint8_t seq, uint8_t type) {
  uint8_t p[1 + GWL_STATUS_BYTES];
  p[0] = type;
  status_payload(p + 1);
  send(seq, GWL_T_ACK, p, sizeof p, true);
}

void nack(uint8_t seq, uint8_t type, uint8_t reason, uint16_t detail) {
  uint8_t p[GWL_NACK_INFO_BYTES] = {type, reason, (uint8_t)detail, (uint8_t)(detail >> 8)};
  send(seq, GWL_T_NACK, p, sizeof p, true);
}

void print_where(const __FlashStringHelper *what) {
  uint16_t step, call;
  cursor(done_calls, &step, &call);
  Serial.print(what);
  Serial.print(F(" at step "));
  Serial.print(step + 1 > plan.len() ? plan.len() : step + 1);
  Serial.print('/');
  Serial.print(plan.len());
  Serial.print(F(" call "));
  Serial.print(call + 1);
  Serial.print(F(", "));
  Serial.print(done_calls);
  Serial.print('/');
  Serial.print(gws_plan().total_calls);
  Serial.println(F(" calls done"));
}

const __FlashStringHelper *state_name(uint8_t s) {
  switch (s) {
    case GWL_ST_IDLE: return F("idle");
    case GWL_ST_RUNNING: return F("walking");
    case GWL_ST_PAUSED: return F("paused");
    case GWL_ST_STOPPED: return F("stopped");
    case GWL_ST_DONE: return F("done");
    case GWL_ST_UNFINISHED: return F("unfinished");
    case GWL_ST_MOVING: return F("moving");
    default: return F("fault");
  }
}

void print_status() {
  const GwPlanInfo &pl = gws_plan();
  Serial.print(F("status: "));
  Serial.print(state_name(state));
  Serial.print(F(", plan "));
  Serial.print(pl.source == GWL_SRC_EEPROM ? F("eeprom") : F("flash"));
  Serial.print(F(" crc "));
  Serial.print(pl.crc, HEX);
  print_where(F(","));
}

// The mover at the pose last written, at plan time 0 (the plan clock restarted).
void from_held() {
  float from[GW_NJ];
  for (uint8_t j = 0; j < GW_NJ; j++) from[j] = gw_counts_to_deg(held[j]);
  gw_plan_t0 = millis();
  mv->reset(from, 0);
}

// Walk back to neutral from a pose held after `stop` (a stand call from the pose last written).
uint8_t to_neutral() {
  float neutral[GW_NJ];
  gw_neutral_deg(neutral);
  uint16_t nc[GW_NJ];
  gw_pose_counts(neutral, nc);
  if (!have_held || memcmp(nc, held, sizeof held) == 0) return 0;
  from_held();
  // The serial line is read while the servos move (from inside the command that asked for the walk): a
  // command that would move them too waits its turn (busy), a stop stops this ramp.
  ramping = true;
  const uint8_t err = gw_gait_call(*io, *mv, GW_GAIT_STAND);
  ramping = false;
  return err;
}

void fault(uint8_t err) {
  state = GWL_ST_FAULT;
  event();
  gw_board_fault(err);
}

void busy_error() { Serial.println(F("error: busy (walking: stop first)")); }

void jog_clear() {
  memset(jog, 0, sizeof jog);
  jog_back = false;
}

// A stop while the servos ramped to neutral before a walk or motion: it does not begin.
void stopped_early() {
  stop_req = false;
  Serial.println(F("stopped before it began"));
}

bool moving() { return state == GWL_ST_RUNNING || state == GWL_ST_MOVING || ramping; }

bool can_walk() { return !moving() && state != GWL_ST_FAULT; }

void start_walk(uint16_t from, uint16_t rid) {
  auto_start = false;
  const uint8_t err = to_neutral();
  if (err == GW_RUN_STOPPED) return stopped_early();
  if (err) fault(err);
  jog_clear();  // a walk starts from plain neutral
  done_calls = from;
  run_id = rid;
  begun = false;
  stop_req = pause_req = false;
  state = GWL_ST_RUNNING;
  gws_save(done_calls, run_id);
}

void stopped() {
  stop_req = false;
  print_where(F("stopped"));
}

void walk_one() {
  uint8_t err = 0;
  if (!begun) {
    begun = true;
    gw_plan_t0 = millis();
    err = runner.begin(*io, *mv, plan, done_calls);
    if (!err) event();
  }
  if (!err && pause_req) {
    pause_req = false;
    state = GWL_ST_PAUSED;
    print_where(F("paused"));
    event();
    return;
  }
  if (!err && !runner.finished()) {
    err = runner.next(*io, *mv);
    if (!err) {
      done_calls = (uint16_t)runner.done();
      gws_save(done_calls, run_id);
      if (!runner.finished()) event();
    }
  }
  if (!err && runner.finished()) {
    err = runner.finish(*io, *mv);
    if (!err) {
      state = GWL_ST_DONE;
      Serial.println(F("done"));
      event();
      return;
    }
  }
  if (err == GW_RUN_STOPPED) {
    state = GWL_ST_STOPPED;
    stopped();
    event();
  } else if (err) {
    fault(err);
  }
}

void start_manual(char cmd, uint8_t prim, uint16_t n) {
  const uint8_t back = state;
  const uint8_t err = to_neutral();
  if (err && err != GW_RUN_STOPPED) fault(err);
  if (err) return stopped_early();
  jog_clear();
  man_cmd = cmd;
  man_prim = prim;
  man_left = man_n = n;
  man_back = back;
  stop_req = false;
  state = GWL_ST_MOVING;
  float neutral[GW_NJ];
  gw_neutral_deg(neutral);
  gw_plan_t0 = millis();
  mv->reset(neutral, 0);
  Serial.print(F("ok "));
  Serial.print(cmd);
  Serial.print(' ');
  Serial.println(n);
}

void move_one() {
  uint8_t err = 0;
  if (man_left > 0) {
    err = gw_gait_call(*io, *mv, man_prim);
    if (!err) man_left--;
  }
  if (!err && man_left == 0) err = runner.finish(*io, *mv);
  if (err == GW_RUN_STOPPED) {
    stop_req = false;
    state = man_back;
    Serial.print(F("stopped "));
    Serial.print(man_cmd);
    Serial.print(F(" after "));
    Serial.print(man_n - man_left);
    Serial.print('/');
    Serial.println(man_n);
    return;
  }
  if (err) fault(err);
  if (man_left == 0) {
    state = man_back;
    Serial.print(F("done "));
    Serial.print(man_cmd);
    Serial.print(' ');
    Serial.println(man_n);
  }
}

// --- the one-servo jog ---------------------------------------------------------------------------------
bool jog_any() {
  for (uint8_t j = 0; j < GW_NJ; j++)
    if (jog[j]) return true;
  return false;
}

void print_tenths(int16_t t) {
  if (t) Serial.print(t < 0 ? '-' : '+');
  const uint16_t u = (uint16_t)(t < 0 ? -t : t);
  Serial.print(u / 10U);
  Serial.print('.');
  Serial.print(u % 10U);
}

// ": offsets o0 .. o11" (deg, joint order) and the end of the line: the host reads the jog back from it.
void print_offsets() {
  Serial.print(F(": offsets"));
  for (uint8_t j = 0; j < GW_NJ; j++) {
    Serial.print(' ');
    print_tenths(jog[j]);
  }
  Serial.println();
}

// The jog moves in loop() (state MOVING, man_cmd 'j'), so commands are read while it moves.
void jog_start() {
  if (state != GWL_ST_MOVING) {
    man_back = state;
    man_cmd = 'j';
    stop_req = false;
    state = GWL_ST_MOVING;
  }
  jog_dirty = true;
}

const char back_to_neutral_P[] PROGMEM = ": back to neutral";
#define back_to_neutral ((const __FlashStringHelper *)back_to_neutral_P)

// `stop` with the jog held: back to plain neutral.
void jog_cancel() {
  jog_clear();
  jog_back = true;
  jog_start();
  Serial.print(F("ok stop"));
  Serial.println(back_to_neutral);
}

// One move from the pose held to neutral + the offsets, as fast as the rate limiter allows (T = 0: whole
// ticks, no servo faster than GW_SPEED_LIMIT_DEG_S). Offsets changed meanwhile take another move.
void jog_one() {
  jog_dirty = false;
  float to[GW_NJ];
  gw_jog_pose(jog, to);
  from_held();
  const uint8_t err = mv->move(*io, to, 0);
  if (err == GW_RUN_STOPPED) {
    stop_req = false;
    const bool hold = jog_back || !jog_any();  // stopped on the way back: hold here (a move starts from it)
    jog_clear();
    Serial.print(F("stopped jog"));
    if (hold) {
      state = man_back;
      Serial.println(F(", holding"));
    } else {
      jog_back = jog_dirty = true;
      Serial.println(back_to_neutral);
    }
    return;
  }
  if (err) return fault(err);
  if (!jog_dirty) {
    state = man_back;
    jog_back = false;
  }
}

// A servo by joint index (0..11) or profile name ("LF.alpha", any case); GW_NJ if none.
uint8_t servo_of(const char *tok) {
  // "0".."9", "10", "11": its two characters (the second 0 for one digit) against j's
  const uint8_t a = (uint8_t)(tok[0] - '0'), b = tok[1] ? (uint8_t)(tok[1] - '0' + 1) : 0;
  for (uint8_t j = 0; j < GW_NJ; j++)
    if (!strcasecmp_P(tok, gw_servo_names[j]) || (j < 10 ? a == j && !b : a == 1 && b == j - 9 && !tok[2])) return j;
  return GW_NJ;
}

// "+3.5", "-12", "0.5", ".5": degrees with at most one decimal, to tenths (at most 999.9).
bool parse_tenths(const char *s, int16_t *out) {
  const bool neg = *s == '-';
  if (*s == '+' || *s == '-') s++;
  int16_t v = 0;
  uint8_t digits = 0, frac = 0;
  for (; *s; s++) {
    if (*s == '.' && !frac) {
      frac = 1;
    } else if (*s >= '0' && *s <= '9' && digits < 4 && frac < 2) {
      v = (int16_t)(v * 10 + (*s - '0'));
      digits++;
      if (frac) frac++;
    } else {
      return false;
    }
  }
  if (!digits) return false;
  if (frac < 2) v = (int16_t)(v * 10);  // no decimal given
  *out = neg ? (int16_t)-v : v;
  return true;
}

void jog_usage() {
  Serial.println(F("error: j wants SERVO DEG (0..11 or LF.alpha.., -2.5)"));
}

// `j`: the offsets. `j SERVO DEG`: servo SERVO at neutral + DEG (an absolute offset, so a repeat is harmless).
bool jog_cmd(char *ln) {
  if (!ln[1]) {
    Serial.print(F("jog"));
    print_offsets();
    return true;
  }
  char *a = ln + 2;
  char *sp = strchr(a, ' ');
  int16_t t;
  if (!sp || !parse_tenths(sp + 1, &t)) return jog_usage(), true;
  *sp = 0;  // a is the servo now
  const uint8_t j = servo_of(a);
  if (j >= GW_NJ) return jog_usage(), true;
  if (state == GWL_ST_RUNNING || ramping || (state == GWL_ST_MOVING && man_cmd != 'j')) return busy_error(), true;
  int16_t allowed[2];
  const uint8_t r = gw_jog_limit(j, &t, allowed);
  if (r == GW_JOG_OUTSIDE) {  // "error: jog LF.alpha: -20.0..+20.0 (trim range)"
    Serial.print(F("error: jog "));
    Serial.print(GWR_SERVO_NAME(j));
    Serial.print(F(": "));
    print_tenths(allowed[0]);
    Serial.print(F(".."));
    print_tenths(allowed[1]);
    Serial.println(F(" (trim range)"));
    return true;
  }
  jog[j] = t;
  jog_back = false;
  jog_start();
  Serial.print(F("jog "));
  Serial.print(GWR_SERVO_NAME(j));
  Serial.print(' ');
  print_tenths(jog[j]);
  if (r == GW_JOG_CLAMPED) Serial.print(F(" (servo limit)"));
  print_offsets();
  return true;
}

bool resumable() { return state == GWL_ST_PAUSED || state == GWL_ST_STOPPED || state == GWL_ST_UNFINISHED; }

void handle_frame() {
  const uint8_t seq = parser.seq, type = parser.type, len = parser.len;
  const uint8_t *p = parser.payload;
  auto_start = false;  // somebody is talking to the robot: it does not start on its own any more
  framed = true;
  if (type == GWL_T_HELLO) {
    reply_len = 0;  // a new session: forget the answer kept for repeats
    uint8_t info[1 + GWL_HELLO_INFO_BYTES];
    info[0] = type;
    info[1] = GWL_PROTO_VERSION;
    info[2] = GWL_FW_MAJOR;
    info[3] = GWL_FW_MINOR;
    info[4] = GWL_FW_PATCH;
    gwl_put32(info + 5, GW_TABLES_HASH);
    gwl_put16(info + 9, GWL_EE_MAX_STEPS);
    info[11] = GWL_MAX_PAYLOAD;
    info[12] = GW_GAIT_STAND + 1;  // step codes: the primitives and the stand
    gwl_put16(info + 13, GWL_MAX_CALLS);
    send(seq, GWL_T_ACK, info, sizeof info, true);
    reply_seq = seq;
    reply_type = type;
    return;
  }
  if (reply_len && seq == reply_seq && type == reply_type && type != GWL_T_STATUS) {
    Serial.write(reply, reply_len);  // a repeat of the last frame (its answer was lost): answer, do not redo
    return;
  }
  reply_seq = seq;
  reply_type = type;
  const bool moving = ::moving();
  switch (type) {
    case GWL_T_STATUS:
      ack_status(seq, type);
      return;
    case GWL_T_PLAN_BEGIN: {
      if (len != GWL_PLAN_BEGIN_BYTES) return nack(seq, type, GWL_NACK_BAD_LENGTH, len);
      if (moving) return nack(seq, type, GWL_NACK_BUSY, 0);
      if (gwl_get32(p + 8) != GW_TABLES_HASH) return nack(seq, type, GWL_NACK_PROFILE, 0);
      const uint8_t r = gws_upload_begin(gwl_get32(p), gwl_get16(p + 4), gwl_get16(p + 6));
      if (r) return nack(seq, type, r, GWL_EE_MAX_STEPS);
      return ack_status(seq, type);
    }
    case GWL_T_PLAN_CHUNK: {
      if (len < 2 || (len & 1)) return nack(seq, type, GWL_NACK_BAD_LENGTH, len);
      if (moving) return nack(seq, type, GWL_NACK_BUSY, 0);
      uint16_t next = 0;
      const uint8_t r = gws_upload_chunk(gwl_get16(p), p + 2, (uint8_t)((len - 2) / 2), &next);
      if (r) return nack(seq, type, r, next);
      uint8_t a[3] = {type, (uint8_t)next, (uint8_t)(next >> 8)};
      send(seq, GWL_T_ACK, a, sizeof a, true);
      return;
    }
    case GWL_T_PLAN_END: {
      if (moving) return nack(seq, type, GWL_NACK_BUSY, 0);
      uint16_t detail = 0;
      const uint8_t r = gws_upload_end(&detail);
      if (r) return nack(seq, type, r, detail);
      const GwProgress &pr = gws_progress();
      done_calls = 0;
      run_id = pr.run_id;
      state = GWL_ST_IDLE;
      Serial.print(F("plan received: "));
      Serial.print(gws_plan().n_steps);
      Serial.print(F(" steps, "));
      Serial.print(gws_plan().total_calls);
      Serial.println(F(" calls"));
      return ack_status(seq, type);
    }
    case GWL_T_RUN:
    case GWL_T_RESUME: {
      if (len != GWL_RUN_ARGS_BYTES) return nack(seq, type, GWL_NACK_BAD_LENGTH, len);
      if (gwl_get16(p) != gws_plan().crc) return nack(seq, type, GWL_NACK_WRONG_PLAN, gws_plan().crc);
      const uint16_t rid = gwl_get16(p + 2);
      if (state == GWL_ST_RUNNING && rid == run_id) return ack_status(seq, type);  // already walking it
      if (!can_walk()) return nack(seq, type, state == GWL_ST_FAULT ? GWL_NACK_FAULT : GWL_NACK_BUSY, 0);
      if (type == GWL_T_RUN) {
        // the same run again (its answer was lost, or the robot was reset since): never from step 1 twice
        if (rid != 0 && rid == run_id && gws_progress().pos != GWL_NOT_STARTED) return ack_status(seq, type);
        start_walk(0, rid);
      } else {
        if (!resumable()) return nack(seq, type, GWL_NACK_NOTHING_TO_RESUME, 0);
        start_walk(done_calls, rid);
      }
      return ack_status(seq, type);
    }
    case GWL_T_PAUSE:
      if (state == GWL_ST_RUNNING) pause_req = true;
      return ack_status(seq, type);
    case GWL_T_STOP:
      if (moving) stop_req = true;
      else if (jog_any()) jog_cancel();
      return ack_status(seq, type);
    default:
      return nack(seq, type, GWL_NACK_UNKNOWN_TYPE, type);
  }
}

bool motion_cmd(char c, uint8_t *prim) {
  switch (c) {
    case 'f': *prim = GW_PRIM_FORWARD; return true;
    case 'b': *prim = GW_PRIM_REVERSE; return true;
    case 'l': *prim = GW_PRIM_TURN_LEFT; return true;
    case 'r': *prim = GW_PRIM_TURN_RIGHT; return true;
  }
  return false;
}

}  // namespace

bool gw_session_line(char *ln) {
  auto_start = false;
  if (!strcmp_P(ln, PSTR("help"))) {
    Serial.println(F("help: status start stop s pause resume f|b|l|r N (calls: forward back left right) "
                     "j [SERVO DEG]"));
  } else if (!strcmp_P(ln, PSTR("status"))) {
    print_status();
  } else if (!strcmp_P(ln, PSTR("stop")) || !strcmp_P(ln, PSTR("s"))) {
    if (moving()) stop_req = true;
    else if (jog_any()) jog_cancel();
    else Serial.println(F("ok stop (not moving)"));
  } else if (!strcmp_P(ln, PSTR("pause"))) {
    if (state == GWL_ST_RUNNING) pause_req = true;
    else Serial.println(F("ok pause (not walking)"));
  } else if (!strcmp_P(ln, PSTR("start"))) {
    if (!can_walk()) return busy_error(), true;
    start_walk(0, 0);
  } else if (!strcmp_P(ln, PSTR("resume"))) {
    if (!can_walk()) return busy_error(), true;
    if (!resumable()) return Serial.println(F("error: nothing to resume")), true;
    start_walk(done_calls, run_id);
  } else if (ln[0] == 'j' && (!ln[1] || ln[1] == ' ')) {
    return jog_cmd(ln);
  } else {
    uint8_t prim;
    if (!motion_cmd(ln[0], &prim) || ln[1] != ' ') return false;
    uint32_t n = 0;
    const char *d = ln + 2;
    while (*d >= '0' && *d <= '9' && n <= GWL_MAX_COUNT) n = n * 10 + (uint32_t)(*d++ - '0');
    if (d == ln + 2 || *d || n < 1 || n > GWL_MAX_COUNT) {
      Serial.print(F("error: "));
      Serial.print(ln[0]);
      Serial.print(F(" wants a call count 1.."));
      Serial.println(GWL_MAX_COUNT);
      return true;
    }
    if (!can_walk()) return busy_error(), true;
    start_manual(ln[0], prim, (uint16_t)n);
  }
  return true;
}

bool gw_session_stop_asked() { return stop_req; }

void gw_session_pose_written(const uint16_t counts[GW_NJ]) {
  memcpy(held, counts, sizeof held);
  have_held = true;
}

void gw_session_service() {
  while (Serial.available() > 0) {
    const uint8_t c = (uint8_t)Serial.read();
    last_byte_ms = millis();
    const uint8_t r = parser.feed(c);
    if (r == GWL_FRAME) {
      line_len = 0;
      line_bad = false;
      handle_frame();
      continue;
    }
    if (r == GWL_HELD) {
      if (line_len) line_bad = true;  // a frame inside a typed line: that line is not a command
      continue;
    }
    // the line reader (bounded; a line with any byte that is not printable ASCII is ignored)
    if (c == '\n' || c == '\r') {
      const bool whole = line_len && !line_bad;
      char cmd[sizeof line];
      memcpy(cmd, line, line_len);
      cmd[line_len] = 0;
      line_len = 0;  // before the command runs: a command that moves the servos reads the next line meanwhile
      line_bad = false;
      if (whole && !gw_session_line(cmd)) {
        Serial.print(F("error: unknown command '"));
        Serial.print(cmd);
        Serial.println(F("' (help lists the commands)"));
      }
    } else if (c >= 0x20 && c < 0x7F && line_len < sizeof(line) - 1) {
      line[line_len++] = (char)c;
    } else {
      line_bad = true;
    }
  }
  // a frame that stalls is given up (the host sends it again)
  if (parser.busy() && gw_elapsed(millis(), last_byte_ms) > 100) parser.reset();
}

void gw_session_begin(GwRunnerIo &board, GwMover &mover, bool power_on) {
  io = &board;
  mv = &mover;
  const uint8_t err = gws_begin();
  const GwPlanInfo &pl = gws_plan();
  const GwProgress &pr = gws_progress();
  run_id = pr.run_id;
  if (pr.pos == GWL_NOT_STARTED) {
    state = GWL_ST_IDLE;
    done_calls = 0;
  } else {
    done_calls = pr.pos;
    state = pr.pos >= pl.total_calls ? GWL_ST_DONE : GWL_ST_UNFINISHED;
  }
  Serial.println(F("ready"));
  if (err) {
    Serial.println(F("error: the compiled-in plan has an unknown primitive, a zero count or too many calls"));
    state = GWL_ST_FAULT;
    return;
  }
  if (state == GWL_ST_UNFINISHED) print_where(F("unfinished (resume or start)"));
  boot_ms = millis();
#if GW_START_DELAY_MS >= 0
  auto_start = power_on && state != GWL_ST_UNFINISHED;
#else
  (void)power_on;
#endif
}

void gw_session_loop() {
  gw_session_service();
#if GW_START_DELAY_MS >= 0
  if (auto_start && gw_reached(millis(), boot_ms, (uint32_t)GW_START_DELAY_MS)) start_walk(0, 0);
#endif
  if (state == GWL_ST_RUNNING) walk_one();
  else if (state == GWL_ST_MOVING && man_cmd == 'j') jog_one();
  else if (state == GWL_ST_MOVING) move_one();
  else idle();
}
