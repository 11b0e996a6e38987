# The toolchain and board facts, stated once. Both Makefiles include this file, and gridwalk reads it
# (gridwalk.firmware.toolchain()), so the MCU, clock, memory sizes, Debian packages and upload command are
# never typed anywhere else. Plain `NAME = value` lines; $(NAME) refers to another line.

# Debian packages `make test` needs; `make apt` (top-level Makefile) installs the missing ones.
# (chromium: the report's browser checks, tests/report/test_report_browser.py)
APT_PKGS = g++ make gcc-avr avr-libc binutils-avr arduino-core-avr simavr libsimavr-dev chromium

# The board: Arduino UNO.
MCU = atmega328p
F_CPU = 16000000
FLASH_USABLE = 32256
SRAM = 2048
ARDUINO_DIR = /usr/share/arduino/hardware/arduino/avr

# Upload through the UNO's optiboot bootloader (PORT, HEX and BAUD_UPLOAD are filled in by the caller).
BAUD_UPLOAD = 115200
AVRDUDE = avrdude -c arduino -p $(MCU) -P $(PORT) -b $(BAUD_UPLOAD) -D -U flash:w:$(HEX):i
