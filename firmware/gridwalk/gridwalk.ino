// gridwalk firmware for the Arduino UNO + PCA9685 servo shield, 12-servo quadruped.
//
// On power-up: stand in neutral, print "ready", wait for the start signal (GW_START_DELAY_MS or a
// serial line "start"), walk the active plan once ("step i/n <primitive> x<count>" per step), stand still
// in neutral, print "done" and wait for the next command. The active plan is the one received over the link
// (EEPROM) or else the one compiled in (dataArray.h); gw_session runs it and answers the link (frames and
// line mode, docs/protocol.md). Any servo-bus failure stops the motion with "error: ...". Serial at GW_BAUD.
//
// dataArray.h comes from `gridwalk run`, gw_profile.h from `gridwalk robot export`; `gridwalk firmware
// build RUN_DIR` puts both beside this file in RUN_DIR/firmware/gridwalk/ so it opens in the Arduino IDE.
#include <Arduino.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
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

static void idle() {
  set_sleep_mode(SLEEP_MODE_IDLE);  // woken by the millis() timer or serial input
  sleep_mode();
}

static void halt() {
  Serial.flush();
  cli();
  set_sleep_mode(SLEEP_MODE_PWR_DOWN);  // the PCA9685 keeps holding the last pose
  sleep_enable();
  sleep_cpu();
  for (;;) {
  }
}

static void fail_i2c(uint8_t err) {
  Serial.print(F("error: pca9685 at 0x"));
  Serial.print(pca.addr(), HEX);
  Serial.print(F(": "));
  Serial.print(gw_i2c_error_name(err));
  Serial.print(F(" (twsr 0x"));
  Serial.print(pca.last_status(), HEX);
  Serial.println(F("), stopped"));
  halt();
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

class UnoIo : public GwRunnerIo {
 public:
  void wait_until(uint32_t t_rel) {
    while (!gw_reached(millis(), gw_plan_t0, t_rel)) {
      gw_session_service();  // frames and commands are answered while the servos move
      idle();
    }
  }
  uint8_t write_pose(const uint16_t counts[GW_NJ]) {
    if (gw_session_stop_asked()) return GW_RUN_STOPPED;  // hold the pose of the last tick
    uint16_t off[16];
    for (uint8_t i = 0; i < ch_count; i++) off[i] = 0xFFFF;  // channels between ours: off
    for (uint8_t j = 0; j < GW_NJ; j++) off[slot_of_joint[j]] = counts[j];
    const uint8_t err = pca.write_channels(ch_first, ch_count, off);
    if (!err) gw_session_pose_written(counts);
    return err;
  }
  void log_step(uint16_t i, uint16_t n, uint8_t prim, uint16_t count) {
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

void setup() {
  Serial.begin(GW_BAUD);
  map_channels();
  uint8_t err = pca.begin(GW_PCA9685_ADDR, GW_PCA9685_PRESCALE, GW_I2C_HZ);
  if (err) fail_i2c(err);
  float neutral[GW_NJ];
  gw_neutral_deg(neutral);
  uint16_t counts[GW_NJ];
  gw_pose_counts(neutral, counts);
  err = io.write_pose(counts);  // stand in neutral while waiting
  if (err) fail_i2c(err);
  gw_session_begin(io, mover, true);
}

void loop() {
  gw_session_loop();
}
