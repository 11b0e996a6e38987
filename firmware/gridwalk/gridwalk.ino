// gridwalk firmware for the Arduino UNO + PCA9685 servo shield, 12-servo quadruped.
//
// What it does from the first second (docs/firmware.md, "Power-on, reset, stop"):
// - Power-on (the shield's PCA9685 starts asleep, every output off; servo positions unknown): "power-on", then
//   a soft start: the legs are switched on one at a time into neutral, GW_SOFT_START_LEG_MS apart, so only
//   three servos jump (and draw their surge) at once. Then the session: "ready", and the start rule
//   (GW_START_DELAY_MS in neutral or a serial "start"; -1: only "start").
// - Any other reset (reset button, the DTR auto-reset when a serial monitor opens, brown-out, watchdog): the
//   PCA9685 still drives the last pose. "reset: not a power-on, waiting for start"; the pose is read back and
//   ramped to neutral within the servo speed limit (the chip is never put to sleep, which would cut the PWM),
//   and the session waits for an explicit command: a reset never walks the plan again on its own. Told apart
//   by a magic word in .noinit RAM and the PCA9685's MODE1/PRESCALE/LED registers (MCUSR is useless on a UNO:
//   Optiboot clears it before the sketch runs).
// - Walking: gw_session reads the serial line every tick (frames and line mode, docs/protocol.md); `stop`/`s`
//   or the stop button (profile [board]) holds the pose after the current tick.
// - A servo-bus transfer that fails is tried GW_I2C_TRIES times; if the bus stays down, ALL_LED_OFF is tried
//   (and OE driven high where the shield wires it), "error: ..." printed, and the MCU halts.
// - The watchdog (GW_WATCHDOG) turns a hang into a reset, which then waits.
// The active plan is the one received over the link (EEPROM) or else the one compiled in (dataArray.h).
//
// dataArray.h comes from `gridwalk run`, gw_profile.h from `gridwalk robot export`; `gridwalk firmware
// build RUN_DIR` puts both beside this file in RUN_DIR/firmware/gridwalk/ so it opens in the Arduino IDE.
#include <Arduino.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <string.h>

#include "gw_config.h"
#include "gw_motion.h"
#include "gw_pca9685.h"
#include "gw_robot.h"
#include "gw_runner.h"
#include "gw_session.h"

static GwPca9685 pca;
static GwMover mover;
static uint8_t ch_first, ch_count;
static int8_t slot_of_joint[GW_NJ];  // index into the burst of joint j
static bool session_begun;            // input is the session's only once it has begun

// Survive every reset but a power loss (the C runtime does not clear .noinit): a power-on finds garbage.
#define GW_BOOT_MAGIC 0x6777426FUL
static uint32_t boot_magic __attribute__((section(".noinit")));
static uint8_t mcusr_at_boot __attribute__((section(".noinit")));

// Runs before the C runtime and main(): after a watchdog reset the watchdog stays on (at 16 ms) and would
// reset the board again before setup() when no bootloader switches it off (ISP-flashed boards, simavr).
void gw_early_init(void) __attribute__((naked, used, section(".init3")));
void gw_early_init(void) {
  mcusr_at_boot = MCUSR;
  MCUSR = 0;
  wdt_disable();
}

static void feed() {
#if GW_WATCHDOG
  wdt_reset();
#endif
}

static void idle() {
  set_sleep_mode(SLEEP_MODE_IDLE);  // woken by the millis() timer or serial input
  sleep_mode();
}

static void halt() {
  Serial.flush();
  wdt_disable();
  cli();
  set_sleep_mode(SLEEP_MODE_PWR_DOWN);  // the PCA9685 keeps holding the last pose
  sleep_enable();
  sleep_cpu();
  for (;;) {
  }
}

// The bus is down: switch every output off so no servo keeps fighting, say so, and wait safely.
static void fail_i2c(uint8_t err) {
  const uint8_t twsr = pca.last_status();
#if GW_OE_PIN >= 0
  digitalWrite(GW_OE_PIN, HIGH);  // /OE high: every output off, whatever the chip holds
#endif
  bool off = false;
  for (uint8_t attempt = 0; attempt < GW_ALL_OFF_TRIES && !off; attempt++) {
    pca.recover();
    off = pca.all_off() == GW_I2C_OK;
  }
  Serial.print(F("error: pca9685 at 0x"));
  Serial.print(pca.addr(), HEX);
  Serial.print(F(": "));
  Serial.print(gw_i2c_error_name(err));
  Serial.print(F(" (twsr 0x"));
  Serial.print(twsr, HEX);
  Serial.print(F("); "));
  Serial.print(off ? F("servos off (ALL_LED_OFF)") : F("ALL_LED_OFF not acknowledged"));
#if GW_OE_PIN >= 0
  Serial.print(F(", OE high"));
#endif
  Serial.println(F(", stopped"));
  halt();
}

#if GW_STOP_BUTTON_PIN >= 0
static uint32_t button_low_since;
static bool button_low;
#endif

// The stop button: pressed = low (to GND, internal pull-up) for GW_BUTTON_DEBOUNCE_MS.
static bool button_pressed() {
#if GW_STOP_BUTTON_PIN >= 0
  const uint32_t now = millis();
  if (digitalRead(GW_STOP_BUTTON_PIN) == LOW) {
    if (!button_low) {
      button_low = true;
      button_low_since = now;
    }
    return gw_reached(now, button_low_since, GW_BUTTON_DEBOUNCE_MS);
  }
  button_low = false;
#endif
  return false;
}

static void map_channels() {
  uint8_t lo = 255, hi = 0;
  for (uint8_t j = 0; j < GW_NJ; j++) {
    const uint8_t ch = gwr_channel(j);
    if (ch < lo) lo = ch;
    if (ch > hi) hi = ch;
  }
  ch_first = lo;
  ch_count = (uint8_t)(hi - lo + 1);
  for (uint8_t j = 0; j < GW_NJ; j++) slot_of_joint[j] = (int8_t)(gwr_channel(j) - lo);
}

// One burst of all our channels; joints whose bit is clear in `on_mask` (and channels between ours) are off.
// A failed transfer is tried again (the bus restarted in between) up to GW_I2C_TRIES times in all.
static uint8_t write_burst(const uint16_t counts[GW_NJ], uint16_t on_mask) {
  uint16_t off[16];
  for (uint8_t i = 0; i < ch_count; i++) off[i] = 0xFFFF;
  for (uint8_t j = 0; j < GW_NJ; j++) {
    if (on_mask & (1U << j)) off[slot_of_joint[j]] = counts[j];
  }
  uint8_t err = 0;
  for (uint8_t attempt = 0; attempt < GW_I2C_TRIES; attempt++) {
    err = pca.write_channels(ch_first, ch_count, off);
    if (!err) return 0;
    pca.recover();
  }
  return err;
}

class UnoIo : public GwRunnerIo {
 public:
  void wait_until(uint32_t t_rel) {
    while (!gw_reached(millis(), gw_plan_t0, t_rel)) {
      feed();
      if (session_begun) gw_session_service();  // frames and commands are answered while the servos move
      idle();
    }
  }
  uint8_t write_pose(const uint16_t counts[GW_NJ]) {
    // hold the pose of the last tick
    if (gw_session_stop_asked() || button_pressed()) return GW_RUN_STOPPED;
    const uint8_t err = write_burst(counts, 0x0FFF);
    if (!err) gw_session_pose_written(counts);
    return err;
  }
#ifdef GW_TEST_HANG
  // Tests only (-DGW_TEST_HANG): hang, without feeding the watchdog, when plan step 2 begins.
  void hang_if(uint16_t i) {
    if (i == 2) for (;;) {
      }
  }
#endif
  void log_step(uint16_t i, uint16_t n, uint8_t prim, uint16_t count) {
#ifdef GW_TEST_HANG
    hang_if(i);
#endif
    Serial.print(F("step "));
    Serial.print(i);
    Serial.print('/');
    Serial.print(n);
    Serial.print(' ');
    Serial.print(GWR_PRIM_NAME(prim));
    Serial.print(F(" x"));
    Serial.println(count);
  }
};

static UnoIo io;

void gw_board_fault(uint8_t err) { fail_i2c(err); }

static void hold_ms(uint32_t ms) {
  const uint32_t t0 = millis();
  while (!gw_reached(millis(), t0, ms)) {
    feed();
    idle();
  }
}

// --- power-on versus reset -------------------------------------------------------------------------
// true if the PCA9685 is awake with our prescale and auto-increment and drives a pulse on every servo
// channel: then `held` is that pose in servo degrees.
static bool read_back(float held[GW_NJ]) {
  uint8_t mode, pre;
  if (pca.read_regs(GW_PCA_MODE1, 1, &mode) || pca.read_regs(GW_PCA_PRESCALE, 1, &pre)) return false;
  if ((mode & GW_PCA_MODE1_SLEEP) || !(mode & GW_PCA_MODE1_AI) || pre != GW_PCA9685_PRESCALE) return false;
  uint8_t buf[4 * 16];
  if (pca.read_regs((uint8_t)(GW_PCA_LED0_ON_L + 4 * ch_first), (uint8_t)(4 * ch_count), buf)) return false;
  for (uint8_t j = 0; j < GW_NJ; j++) {
    const uint8_t *r = &buf[4 * slot_of_joint[j]];
    if ((r[1] & GW_PCA_FULL_OFF) || (r[3] & GW_PCA_FULL_OFF)) return false;  // full on / full off
    const uint16_t on = (uint16_t)(r[0] | ((r[1] & 0x0F) << 8));
    const uint16_t offc = (uint16_t)(r[2] | ((r[3] & 0x0F) << 8));
    const uint16_t counts = (uint16_t)((offc - on) & 0x0FFF);
    const float deg = gw_counts_to_deg(counts);
    if (!(deg >= gwr_min_deg(j) - 1.0f && deg <= gwr_max_deg(j) + 1.0f)) return false;
    held[j] = deg;
  }
  return true;
}

// Power-on: positions unknown, outputs off. Every output off first, then one leg at a time in neutral.
static void soft_start(const uint16_t neutral[GW_NJ]) {
  uint8_t err = 0;
  for (uint8_t attempt = 0; attempt < GW_I2C_TRIES; attempt++) {
    err = pca.begin(GW_PCA9685_PRESCALE);
    if (!err) break;
    pca.recover();
  }
  // Every servo channel off: the chip powers up so; after an ALL_LED_OFF and a reset they are off too, but
  // what other channels of ours hold is unknown.
  if (!err) err = write_burst(neutral, 0);
  uint16_t mask = 0;
  for (uint8_t leg = 0; leg < 4 && !err; leg++) {
    mask |= (uint16_t)(7U << (3 * leg));
    err = write_burst(neutral, mask);
    if (!err) hold_ms(GW_SOFT_START_LEG_MS);
  }
  if (!err) gw_session_pose_written(neutral);
  if (err) fail_i2c(err);
}

void setup() {
  Serial.begin(GW_BAUD);
  map_channels();
#if GW_STOP_BUTTON_PIN >= 0
  pinMode(GW_STOP_BUTTON_PIN, INPUT_PULLUP);
#endif
  const bool magic = boot_magic == GW_BOOT_MAGIC;
  boot_magic = GW_BOOT_MAGIC;
  pca.init_bus(GW_PCA9685_ADDR, GW_I2C_HZ);
  float neutral[GW_NJ];
  gw_neutral_deg(neutral);
  uint16_t counts[GW_NJ];
  gw_pose_counts(neutral, counts);
  float held[GW_NJ];
  const bool holding = read_back(held);
  // Not a power-on if RAM kept our word, the chip kept our set-up, or (without Optiboot) MCUSR says so.
  const bool power_on = !magic && !holding && !(mcusr_at_boot & (_BV(WDRF) | _BV(BORF) | _BV(EXTRF)));
  if (power_on) Serial.println(F("power-on"));
  else Serial.println(F("reset: not a power-on, waiting for start"));
#if GW_WATCHDOG
  wdt_enable(GW_WATCHDOG_TIMEOUT);
#endif
  if (holding) {
    // The servos hold the pose of before the reset: keep the PWM running and ramp to neutral from there,
    // within the speed limit (the mover lengthens the stand move as far as a servo needs).
    uint8_t err = pca.resume();
    gw_plan_t0 = millis();
    mover.reset(held, 0);
    GwFeet stand;
    if (!err) err = mover.move(io, neutral, gw_gait_get_move(GW_GAIT_STAND, 0, stand));
    if (err && err != GW_RUN_STOPPED) fail_i2c(err);
  } else {
    soft_start(counts);
  }
#if GW_OE_PIN >= 0
  pinMode(GW_OE_PIN, OUTPUT);
  digitalWrite(GW_OE_PIN, LOW);  // outputs enabled once the chip holds a safe pose
#endif
  session_begun = true;
  gw_session_begin(io, mover, power_on);
}

void loop() {
  feed();
  gw_session_loop();
}
