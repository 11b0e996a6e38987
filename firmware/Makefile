# gridwalk firmware: a plain Makefile for the Arduino UNO (ATmega328P, 16 MHz).
#
#   make PLAN_DIR=DIR_WITH_dataArray.h [PROFILE_DIR=DIR_WITH_gw_profile.h] [BUILD=build] [START_DELAY_MS=ms]
#        (without START_DELAY_MS the sketch's gw_config.h decides, as in the Arduino IDE; EXTRA_DEFS=-D...
#        adds defines, e.g. the tests' -DGW_TEST_HANG_AT_STEP=2)
#   make size        flash and SRAM use of the built ELF
#   make host        the motion core built with the host g++ (build/host/gw_host)
#   make harness     the simavr harness (build/gw_sim)
#   make test        toolchain check + build + host tests + simavr check (pytest tests/firmware)
#   make flash PORT=/dev/ttyACM0
#
# It builds the sketch in gridwalk/ against Debian's ArduinoCore-avr (package arduino-core-avr) so the
# very same sources also open in the Arduino IDE / arduino-cli. Without PROFILE_DIR, gw_profile.h is
# generated from PROFILE (default: the package's default robot profile) by `gridwalk robot export`.

MCU            ?= atmega328p
F_CPU          ?= 16000000L
ARDUINO_DIR    ?= /usr/share/arduino/hardware/arduino/avr
BUILD          ?= build
TOP            := $(abspath ..)
PYTHON         ?= $(firstword $(wildcard $(TOP)/.venv/bin/python) python3)
PLAN_DIR       ?= $(TOP)/tests/firmware/fixtures/paper
PROFILE        ?=
PROFILE_DIR    ?= $(BUILD)/profile
START_DELAY_MS ?=
EXTRA_DEFS     ?=
PORT           ?= /dev/ttyACM0
BAUD_UPLOAD    ?= 115200

CC      = avr-gcc
CXX     = avr-g++
AR      = avr-gcc-ar
OBJCOPY = avr-objcopy
SIZE    = avr-size

SKETCH  := gridwalk
SKDIR   ?= $(SKETCH)
CORE    := $(ARDUINO_DIR)/cores/arduino
VARIANT := $(ARDUINO_DIR)/variants/standard

DEFS    := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
           -DDECIMAL_DIG=__DECIMAL_DIG__
CORE_INC := -I$(CORE) -I$(VARIANT)
OPT     := -Os -g -ffunction-sections -fdata-sections -flto
CFLAGS  := $(OPT) -std=gnu11 $(DEFS) $(CORE_INC)
CXXFLAGS:= $(OPT) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -fpermissive $(DEFS) $(CORE_INC)
WARN    := -Wall -Wextra
LDFLAGS := -Os -g -flto -fuse-linker-plugin -Wl,--gc-sections -mmcu=$(MCU)

SK_SRCS := $(wildcard $(SKDIR)/*.cpp)
SK_HDRS := $(wildcard $(SKDIR)/*.h)
SK_FLAGS = $(CXXFLAGS) $(WARN) -I$(abspath $(PLAN_DIR)) -I$(abspath $(PROFILE_DIR)) \
           $(if $(START_DELAY_MS),-DGW_START_DELAY_MS=$(START_DELAY_MS)) $(EXTRA_DEFS)

CORE_C   := $(wildcard $(CORE)/*.c)
CORE_CPP := $(wildcard $(CORE)/*.cpp)
CORE_S   := $(wildcard $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S))
SK_OBJ   := $(BUILD)/sketch/$(SKETCH).ino.o $(patsubst $(SKDIR)/%.cpp,$(BUILD)/sketch/%.o,$(SK_SRCS))

ELF := $(BUILD)/$(SKETCH).elf
HEX := $(BUILD)/$(SKETCH).hex

.PHONY: all size host harness test clean flash flash-cmd check-toolchain profile toolchain
.DELETE_ON_ERROR:

all: $(HEX)

check-toolchain:
	@command -v $(CC) >/dev/null || { echo "avr-gcc missing: apt-get install gcc-avr avr-libc binutils-avr"; exit 1; }
	@test -f $(CORE)/Arduino.h || { echo "Arduino core missing: apt-get install arduino-core-avr"; exit 1; }
	@test -f $(abspath $(PLAN_DIR))/dataArray.h || { echo "no dataArray.h in PLAN_DIR=$(PLAN_DIR)"; exit 1; }

# --- generated robot tables (only when PROFILE_DIR was not given) ---
$(BUILD)/profile/gw_profile.h:
	@mkdir -p $(dir $@)
	$(PYTHON) -m gridwalk robot export $(if $(PROFILE),$(abspath $(PROFILE))) --out $(abspath $(BUILD)/profile) >/dev/null

profile: $(PROFILE_DIR)/gw_profile.h

# --- Arduino core archive ---
$(BUILD)/core/%.c.o: $(CORE)/%.c
	@mkdir -p $(dir $@)
	$(CC) -c $(CFLAGS) $< -o $@
$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(dir $@)
	$(CXX) -c $(CXXFLAGS) $< -o $@
$(BUILD)/core/%.S.o: $(CORE)/%.S
	@mkdir -p $(dir $@)
	$(CC) -c -g -x assembler-with-cpp -flto $(DEFS) $(CORE_INC) $< -o $@
$(BUILD)/core.a: $(CORE_OBJ)
	rm -f $@
	$(AR) rcs $@ $^

# --- the sketch ---
HDR_DEPS = $(SK_HDRS) $(abspath $(PLAN_DIR))/dataArray.h $(PROFILE_DIR)/gw_profile.h

$(BUILD)/sketch/$(SKETCH).ino.o: $(SKDIR)/$(SKETCH).ino $(HDR_DEPS) | check-toolchain
	@mkdir -p $(dir $@)
	$(CXX) -c -x c++ $(SK_FLAGS) -include Arduino.h $< -o $@
$(BUILD)/sketch/%.o: $(SKDIR)/%.cpp $(HDR_DEPS) | check-toolchain
	@mkdir -p $(dir $@)
	$(CXX) -c $(SK_FLAGS) $< -o $@

$(ELF): $(SK_OBJ) $(BUILD)/core.a
	$(CC) $(LDFLAGS) -o $@ $(SK_OBJ) $(BUILD)/core.a -lm
$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

size: $(ELF)
	@$(SIZE) -C --mcu=$(MCU) $(ELF)

# --- host build of the motion core (system g++) ---
HOST_CXX   ?= g++
HOST_SRCS  := $(SKDIR)/gw_motion.cpp $(SKDIR)/gw_runner.cpp $(SKDIR)/gw_console.cpp host/gw_host.cpp
$(BUILD)/host/gw_host: $(HOST_SRCS) $(HDR_DEPS) 
	@mkdir -p $(dir $@)
	$(HOST_CXX) -std=c++11 -O1 -g -Wall -Wextra -Ihost -I$(SKDIR) -I$(abspath $(PLAN_DIR)) -I$(abspath $(PROFILE_DIR)) \
	  $(HOST_SRCS) -o $@ -lm
host: $(BUILD)/host/gw_host

# --- simavr harness ---
$(BUILD)/gw_sim: harness/gw_sim.c
	@mkdir -p $(dir $@)
	cc -O2 -Wall -Wextra -o $@ $< -lsimavr -lm
harness: $(BUILD)/gw_sim

# --- tests: everything the pytest suite for the firmware checks ---
# Installs the AVR toolchain, simavr and the Arduino core when missing (Debian; root or sudo).
TOOL_PKGS := gcc-avr avr-libc binutils-avr simavr libsimavr-dev arduino-core-avr
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
toolchain:
	@missing=$$(for p in $(TOOL_PKGS); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then echo "installing: $$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; fi

test: toolchain
	cd $(TOP) && $(PYTHON) -m pytest -q tests/firmware

# --- upload to a real UNO (optiboot, 115200 baud) ---
flash-cmd:
	@echo avrdude -c arduino -p $(MCU) -P $(PORT) -b $(BAUD_UPLOAD) -D -U flash:w:$(HEX):i
flash: $(HEX)
	avrdude -c arduino -p $(MCU) -P $(PORT) -b $(BAUD_UPLOAD) -D -U flash:w:$(HEX):i

clean:
	rm -rf $(BUILD)
