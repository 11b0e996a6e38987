# The toolchain and board facts, stated once. Both Makefiles include this file, and gridwalk reads it
# (gridwalk.firmware.toolchain()), so the MCU, clock, memory sizes, Debian packages and upload command are
# never typed anywhere else. Plain `NAME = value` lines; $(NAME) refers to another line.

# Debian packages `make test` needs; `make apt` (top-level Makefile) installs the missing ones.
# (chromium: the report's browser checks, tests/report/test_report_browser.py; arduino-builder: the Arduino
# IDE's build of a sketch folder, tests/firmware/test_firmware_cli.py)
APT_PKGS = g++ make gcc-avr avr-libc binutils-avr arduino-core-avr simavr libsimavr-dev chromium arduino-builder

# The board: Arduino UNO.
MCU = atmega328p
F_CPU = 16000000
FLASH_USABLE = 32256
SRAM = 2048
ARDUINO_DIR = /usr/share/arduino/hardware/arduino/avr

# The Arduino IDE's build of a sketch folder, as Debian's arduino-builder (1.3.25) runs it for an UNO. The
# DECIMAL_DIG flag works around ArduinoCore-avr 1.8.7 with Debian's avr-gcc 5.4 (WString.cpp); without the ctags
# prefs it stops at "ctags pattern is missing". BUILD_PATH and INO are filled in by the caller.
ARDUINO_BUILDER = arduino-builder -compile -hardware /usr/share/arduino/hardware -hardware /usr/share/arduino-builder -tools /usr/bin -fqbn arduino:avr:uno -build-path $(BUILD_PATH) -prefs tools.ctags.path=/usr/bin -prefs tools.ctags.cmd.path=/usr/bin/arduino-ctags -prefs compiler.cpp.extra_flags=-DDECIMAL_DIG=__DECIMAL_DIG__ $(INO)

# Upload through the UNO's optiboot bootloader (PORT, HEX and BAUD_UPLOAD are filled in by the caller).
BAUD_UPLOAD = 115200
AVRDUDE = avrdude -c arduino -p $(MCU) -P $(PORT) -b $(BAUD_UPLOAD) -D -U flash:w:$(HEX):i
