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
  GW_I2C_DATA_NACK = 4     // a data byte was not acknowledged
};

// PCA9685 registers used here.
enum {
  GW_PCA_MODE1 = 0x00,
  GW_PCA_MODE2 = 0x01,
  GW_PCA_LED0_ON_L = 0x06,
  GW_PCA_PRESCALE = 0xFE
};
enum {
  GW_PCA_MODE1_RESTART = 0x80,
  GW_PCA_MODE1_AI = 0x20,
  GW_PCA_MODE1_SLEEP = 0x10,
  GW_PCA_MODE2_OUTDRV = 0x04
};

class GwPca9685 {
 public:
  // Sets up the TWI at scl_hz and the chip: sleep, prescale, wake, auto-increment, totem-pole outputs.
  uint8_t begin(uint8_t addr7, uint8_t prescale, uint32_t scl_hz);
  // Writes channels first..first+n-1 in one auto-increment burst; off[i] = counts (0..4095) of
  // channel first+i, 0xFFFF = full off. The pulse starts at count 0.
  uint8_t write_channels(uint8_t first, uint8_t n, const uint16_t *off);
  uint8_t write_reg(uint8_t reg, uint8_t value);
  // Last raw TWI status (TWSR & 0xF8) seen when an error happened.
  uint8_t last_status() const { return status_; }
  uint8_t addr() const { return addr7_; }

 private:
  uint8_t start_write();
  uint8_t send(uint8_t b);
  void stop();
  uint8_t wait();
  uint8_t addr7_;
  uint8_t status_;
};

// Human-readable name of a GwI2cResult (flash string on AVR).
const char *gw_i2c_error_name(uint8_t err);

#endif
