// gridwalk firmware: a small PCA9685 driver over the ATmega328P's TWI, polled, with
// timeouts, checking every acknowledge. No Wire library: the driver owns the TWI unit.
#ifndef GW_PCA9685_H
#define GW_PCA9685_H

#include <stdint.h>

// Result of a bus operation: 0 is success.
enum GwI2cResult {
  GW_I2C_OK = 0,
  GW_I2C_TIMEOUT = 1,      // TWINT never came (bus stuck, no pull-ups)
  GW_I2C_START = 2,        // START not transmitted
  GW_I2C_ADDR_NACK = 3,    // nobody answered the address
  GW_I2C_DATA_NACK = 4,    // a data byte was not acknowledged
  GW_I2C_READ = 5          // a read was not answered as the protocol says
};

// PCA9685 registers used here.
enum {
  GW_PCA_MODE1 = 0x00,
  GW_PCA_MODE2 = 0x01,
  GW_PCA_LED0_ON_L = 0x06,
  GW_PCA_ALL_LED_OFF_H = 0xFD,
  GW_PCA_PRESCALE = 0xFE
};
enum {
  GW_PCA_MODE1_RESTART = 0x80,
  GW_PCA_MODE1_AI = 0x20,
  GW_PCA_MODE1_SLEEP = 0x10,
  GW_PCA_MODE2_OUTDRV = 0x04
};

enum { GW_PCA_FULL_OFF = 0x10 };  // bit 4 of LEDn_OFF_H / ALL_LED_OFF_H

class GwPca9685 {
 public:
  // Sets up the TWI unit only (no bus traffic): the chip keeps whatever it holds.
  void init_bus(uint8_t addr7, uint32_t scl_hz);
  // Sets up the chip: sleep, prescale, wake, auto-increment, totem-pole outputs. Sleeping stops every
  // output, so this is for a chip that is not driving servos yet (power-on).
  uint8_t begin(uint8_t prescale);
  // After an MCU-only reset the chip still drives the servos: auto-increment and totem pole without
  // sleeping (the PWM never stops).
  uint8_t resume();
  // Reads n registers from reg on (auto-increment must be on for n > 1).
  uint8_t read_regs(uint8_t reg, uint8_t n, uint8_t *out);
  // Every output off at once (ALL_LED_OFF_H full-off bit): the servos go limp instead of fighting.
  uint8_t all_off() { return write_reg(GW_PCA_ALL_LED_OFF_H, GW_PCA_FULL_OFF); }
  // Gives the bus a fresh start after an error (TWI unit off and on, STOP).
  void recover();
  // Writes channels first..first+n-1 in one auto-increment burst; off[i] = counts (0..4095) of
  // channel first+i, 0xFFFF = full off. The pulse starts at count 0.
  uint8_t write_channels(uint8_t first, uint8_t n, const uint16_t *off);
  uint8_t write_reg(uint8_t reg, uint8_t value);
  // Last raw TWI status (TWSR & 0xF8) seen when an error happened.
  uint8_t last_status() const { return status_; }
  uint8_t addr() const { return addr7_; }

 private:
  uint8_t start_write();
  uint8_t start(uint8_t sla);
  uint8_t send(uint8_t b);
  void stop();
  uint8_t wait();
  uint8_t addr7_;
  uint8_t status_;
  uint8_t twbr_;
};

// Human-readable name of a GwI2cResult, kept in flash (Serial.print prints it from there; no SRAM copy).
class __FlashStringHelper;
const __FlashStringHelper *gw_i2c_error_name(uint8_t err);

#endif
