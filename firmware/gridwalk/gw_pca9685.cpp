// gridwalk firmware: PCA9685 over TWI (ATmega328P registers, polled). See gw_pca9685.h.
#include "gw_size.h"  // first: the code-size options
#include "gw_pca9685.h"

#include <avr/io.h>
#include <avr/pgmspace.h>
#include <util/delay.h>

// TWI status codes (datasheet, master transmitter)
#define GW_TW_START 0x08
#define GW_TW_REP_START 0x10
#define GW_TW_MT_SLA_ACK 0x18
#define GW_TW_MT_DATA_ACK 0x28
#define GW_TW_MR_SLA_ACK 0x40
#define GW_TW_MR_DATA_ACK 0x50
#define GW_TW_MR_DATA_NACK 0x58

// About 20 ms at 16 MHz: far longer than one byte at 100-400 kHz, short enough not to hang.
#define GW_TWI_SPIN_LIMIT 40000U

uint8_t GwPca9685::wait() {
  uint16_t n = 0;
  while (!(TWCR & _BV(TWINT))) {
    if (++n >= GW_TWI_SPIN_LIMIT) return GW_I2C_TIMEOUT;
  }
  return GW_I2C_OK;
}

// simavr 1.6 leaves TWINT set for a while after a TWCR write that follows a delayed status (it sets the
// new status 9 us later): a reader would take the old status and the old byte. On a real chip TWINT drops
// at once, so waiting (briefly, bounded) for it to drop first costs nothing there.
static void settle() {
  for (uint16_t n = 0; (TWCR & _BV(TWINT)) && n < 400; n++) {
  }
}

uint8_t GwPca9685::start(uint8_t sla) {
  TWCR = _BV(TWINT) | _BV(TWSTA) | _BV(TWEN);
  if (wait() != GW_I2C_OK) { status_ = TWSR & 0xF8; return GW_I2C_TIMEOUT; }
  uint8_t st = TWSR & 0xF8;
  if (st != GW_TW_START && st != GW_TW_REP_START) { status_ = st; return GW_I2C_START; }
  TWDR = sla;
  TWCR = _BV(TWINT) | _BV(TWEN);
  if (sla & 1) settle();
  if (wait() != GW_I2C_OK) { status_ = TWSR & 0xF8; return GW_I2C_TIMEOUT; }
  st = TWSR & 0xF8;
  // Real chips report 0x18 (write) / 0x40 (read) here; simavr 1.6 reports a write address ACK as 0x28
  // (as Wire also accepts).
  const bool ok = (sla & 1) ? st == GW_TW_MR_SLA_ACK : (st == GW_TW_MT_SLA_ACK || st == GW_TW_MT_DATA_ACK);
  if (!ok) { status_ = st; return GW_I2C_ADDR_NACK; }
  return GW_I2C_OK;
}

uint8_t GwPca9685::start_write() { return start((uint8_t)(addr7_ << 1)); }

uint8_t GwPca9685::send(uint8_t b) {
  TWDR = b;
  TWCR = _BV(TWINT) | _BV(TWEN);
  if (wait() != GW_I2C_OK) { status_ = TWSR & 0xF8; return GW_I2C_TIMEOUT; }
  uint8_t st = TWSR & 0xF8;
  if (st != GW_TW_MT_DATA_ACK) { status_ = st; return GW_I2C_DATA_NACK; }
  return GW_I2C_OK;
}

void GwPca9685::stop() {
  TWCR = _BV(TWINT) | _BV(TWSTO) | _BV(TWEN);
  uint16_t n = 0;
  while ((TWCR & _BV(TWSTO)) && ++n < GW_TWI_SPIN_LIMIT) {
  }
}

uint8_t GwPca9685::write_reg(uint8_t reg, uint8_t value) {
  uint8_t r = start_write();
  if (r == GW_I2C_OK) r = send(reg);
  if (r == GW_I2C_OK) r = send(value);
  stop();
  return r;
}

void GwPca9685::init_bus(uint8_t addr7, uint32_t scl_hz) {
  addr7_ = addr7;
  status_ = 0;
  twbr_ = (uint8_t)(((F_CPU / scl_hz) - 16UL) / 2UL);
  PORTC |= _BV(PORTC4) | _BV(PORTC5);  // internal pull-ups on SDA/SCL (the shield has its own too)
  TWSR = 0;                            // prescaler 1
  TWBR = twbr_;
  TWCR = _BV(TWEN);
}

void GwPca9685::recover() {
  TWCR = 0;  // release SDA/SCL
  _delay_us(50);
  TWSR = 0;
  TWBR = twbr_;
  TWCR = _BV(TWEN);
  stop();
}

uint8_t GwPca9685::resume() {
  uint8_t r = write_reg(GW_PCA_MODE2, GW_PCA_MODE2_OUTDRV);
  if (r == GW_I2C_OK) r = write_reg(GW_PCA_MODE1, GW_PCA_MODE1_AI);
  return r;
}

uint8_t GwPca9685::read_regs(uint8_t reg, uint8_t n, uint8_t *out) {
  uint8_t r = start_write();
  if (r == GW_I2C_OK) r = send(reg);
  if (r == GW_I2C_OK) r = start((uint8_t)((addr7_ << 1) | 1));  // repeated START, read
  for (uint8_t i = 0; i < n && r == GW_I2C_OK; i++) {
    const bool last = i + 1 == n;
    TWCR = _BV(TWINT) | _BV(TWEN) | (last ? 0 : _BV(TWEA));  // ACK all but the last byte
    settle();
    if (wait() != GW_I2C_OK) { status_ = TWSR & 0xF8; r = GW_I2C_TIMEOUT; break; }
    const uint8_t st = TWSR & 0xF8;
    if (st != (last ? GW_TW_MR_DATA_NACK : GW_TW_MR_DATA_ACK)) { status_ = st; r = GW_I2C_READ; break; }
    out[i] = TWDR;
  }
  stop();
  return r;
}

uint8_t GwPca9685::begin(uint8_t prescale) {
  uint8_t r = write_reg(GW_PCA_MODE1, GW_PCA_MODE1_SLEEP);  // oscillator off: PRESCALE is writable
  if (r == GW_I2C_OK) r = write_reg(GW_PCA_PRESCALE, prescale);
  if (r == GW_I2C_OK) r = write_reg(GW_PCA_MODE2, GW_PCA_MODE2_OUTDRV);
  if (r == GW_I2C_OK) r = write_reg(GW_PCA_MODE1, GW_PCA_MODE1_AI);  // wake
  if (r != GW_I2C_OK) return r;
  _delay_us(600);  // the oscillator needs 500 us
  return write_reg(GW_PCA_MODE1, GW_PCA_MODE1_RESTART | GW_PCA_MODE1_AI);
}

uint8_t GwPca9685::write_channels(uint8_t first, uint8_t n, const uint16_t *off) {
  uint8_t r = start_write();
  if (r == GW_I2C_OK) r = send((uint8_t)(GW_PCA_LED0_ON_L + 4 * first));
  for (uint8_t i = 0; i < n && r == GW_I2C_OK; i++) {
    uint16_t c = off[i];
    uint8_t off_l = 0, off_h = 0x10;  // full off
    if (c != 0xFFFF) {
      if (c > 4095) c = 4095;
      off_l = (uint8_t)(c & 0xFF);
      off_h = (uint8_t)(c >> 8);
    }
    r = send(0);  // ON_L
    if (r == GW_I2C_OK) r = send(0);  // ON_H
    if (r == GW_I2C_OK) r = send(off_l);
    if (r == GW_I2C_OK) r = send(off_h);
  }
  stop();
  return r;
}

// The names stay in flash (a Print prints a __FlashStringHelper from there); this file needs no Arduino.h.
#define GW_FLASH_STR(s) (reinterpret_cast<const __FlashStringHelper *>(PSTR(s)))

const __FlashStringHelper *gw_i2c_error_name(uint8_t err) {
  switch (err) {
    case GW_I2C_OK: return GW_FLASH_STR("ok");
    case GW_I2C_TIMEOUT: return GW_FLASH_STR("bus timeout");
    case GW_I2C_START: return GW_FLASH_STR("start failed");
    case GW_I2C_ADDR_NACK: return GW_FLASH_STR("address not acknowledged");
    case GW_I2C_DATA_NACK: return GW_FLASH_STR("data not acknowledged");
    case GW_I2C_READ: return GW_FLASH_STR("read not answered");
  }
  return GW_FLASH_STR("unknown");
}
