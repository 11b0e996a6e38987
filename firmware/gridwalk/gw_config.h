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

// A failed servo-bus transfer is tried this many times in all (the bus restarted in between); then
// ALL_LED_OFF is tried GW_ALL_OFF_TRIES times and the robot stops.
#ifndef GW_I2C_TRIES
#define GW_I2C_TRIES 3
#endif
#ifndef GW_ALL_OFF_TRIES
#define GW_ALL_OFF_TRIES 5
#endif

// Power-on soft start: the legs are switched on one at a time, this far apart (ms).
#ifndef GW_SOFT_START_LEG_MS
#define GW_SOFT_START_LEG_MS 250
#endif

// A stop button must read low this long (ms) to count: contact bounce is not a stop.
#ifndef GW_BUTTON_DEBOUNCE_MS
#define GW_BUTTON_DEBOUNCE_MS 10
#endif

// Watchdog: the main loop feeds it at every tick and while waiting; a hang longer than the timeout
// resets the board, which then stands and waits for "start". The longest work between feeds is a pose
// burst with its retries (3 x 20 ms of bus timeout at worst).
#ifndef GW_WATCHDOG
#define GW_WATCHDOG 1
#endif
#ifndef GW_WATCHDOG_TIMEOUT
#define GW_WATCHDOG_TIMEOUT WDTO_500MS
#endif

#endif
