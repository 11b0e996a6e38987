// gridwalk firmware: build-time settings (the Makefile passes -D overrides; the Arduino IDE uses these).
#ifndef GW_CONFIG_H
#define GW_CONFIG_H

// Start signal: the plan starts after this many ms in neutral, or earlier on a serial line "start".
// A negative value waits for "start" only.
#ifndef GW_START_DELAY_MS
#define GW_START_DELAY_MS 3000
#endif

#ifndef GW_BAUD
#define GW_BAUD 115200
#endif

// I2C clock: the PCA9685 supports up to 1 MHz; 400 kHz puts a 12-servo burst at about 1.3 ms.
#ifndef GW_I2C_HZ
#define GW_I2C_HZ 400000UL
#endif

#endif
