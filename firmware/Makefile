# gridwalk firmware: a plain Makefile for the Arduino UNO (the board of toolchain.mk).
#
#   make [PLAN_DIR=DIR_WITH_dataArray.h] [PROFILE_DIR=DIR_WITH_gw_profile.h] [BUILD=build] [START_DELAY_MS=ms]
#        (without START_DELAY_MS the sketch's gw_config.h decides, as in the Arduino IDE; EXTRA_DEFS=-D...
#        adds defines, e.g. the tests' -DGW_TEST_HANG)
#   make size        flash and SRAM use of the built ELF
#   make host        the motion core built with the host g++ (build/host/gw_host)
#   make link-host   the link frames and EEPROM store with the host g++ (build/host/gw_link_host)
#   make harness     the simavr harness (build/gw_sim)
#   make flash PORT=/dev/ttyACM0
#
# It builds the sketch in gridwalk/ against Debian's ArduinoCore-avr so the very same sources also open in the
# Arduino IDE / arduino-cli. Without PLAN_DIR, dataArray.h is the paper's 4x4 run (`gridwalk run --map 4x4`);
# without PROFILE_DIR, gw_profile.h is generated from PROFILE (default: the default robot profile). The tests
# (pytest tests/firmware) and `gridwalk firmware build` always pass both.

include $(dir $(lastword $(MAKEFILE_LIST)))toolchain.mk

BUILD          ?= build
PYTHON         ?= $(firstword $(wildcard $(abspath ..)/.venv/bin/python) python3)
PLAN_DIR       ?= $(BUILD)/plan
PROFILE        ?=
PROFILE_DIR    ?= $(BUILD)/profile
START_DELAY_MS ?=
EXTRA_DEFS     ?=
PORT           ?= /dev/ttyACM0

CC      = avr-gcc
CXX     = avr-g++
AR      = avr-gcc-ar
OBJCOPY = avr-objcopy
SIZE    = avr-size

SKETCH  := gridwalk
SKDIR   ?= $(SKETCH)
CORE    := $(ARDUINO_DIR)/cores/arduino
VARIANT := $(ARDUINO_DIR)/variants/standard

DEFS    := -mmcu=$(MCU) -DF_CPU=$(F_CPU)L -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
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

.PHONY: all size host link-host harness clean flash flash-cmd check-toolchain profile
.DELETE_ON_ERROR:

all: $(HEX)

check-toolchain:
	@command -v $(CC) >/dev/null || { echo "avr-gcc missing: install the Debian packages $(APT_PKGS)"; exit 1; }
	@test -f $(CORE)/Arduino.h || { echo "Arduino core missing at $(CORE): install the Debian packages $(APT_PKGS)"; exit 1; }

# --- generated inputs (only when PLAN_DIR / PROFILE_DIR were not given) ---
$(BUILD)/plan/dataArray.h:
	@mkdir -p $(BUILD)
	$(PYTHON) -m gridwalk run --map 4x4 --out $(abspath $(BUILD)/plan) >/dev/null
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
HDR_DEPS = $(SK_HDRS) $(PLAN_DIR)/dataArray.h $(PROFILE_DIR)/gw_profile.h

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
HOST_SRCS  := $(SKDIR)/gw_motion.cpp $(SKDIR)/gw_runner.cpp host/gw_host.cpp
$(BUILD)/host/gw_host: $(HOST_SRCS) $(HDR_DEPS) 
	@mkdir -p $(dir $@)
	$(HOST_CXX) -std=c++11 -O1 -g -Wall -Wextra -Ihost -I$(SKDIR) -I$(abspath $(PLAN_DIR)) -I$(abspath $(PROFILE_DIR)) \
	  $(HOST_SRCS) -o $@ -lm
host: $(BUILD)/host/gw_host

# the link's frame parser and EEPROM store on the host (tests/link)
LINK_HOST_SRCS := $(SKDIR)/gw_link.cpp $(SKDIR)/gw_store.cpp $(SKDIR)/gw_motion.cpp $(SKDIR)/gw_runner.cpp host/gw_link_host.cpp
$(BUILD)/host/gw_link_host: $(LINK_HOST_SRCS) $(HDR_DEPS)
	@mkdir -p $(dir $@)
	$(HOST_CXX) -std=c++11 -O1 -g -Wall -Wextra -Ihost -I$(SKDIR) -I$(abspath $(PLAN_DIR)) -I$(abspath $(PROFILE_DIR)) \
	  $(LINK_HOST_SRCS) -o $@ -lm
link-host: $(BUILD)/host/gw_link_host

# --- simavr harness ---
$(BUILD)/gw_sim: harness/gw_sim.c
	@mkdir -p $(dir $@)
	cc -O2 -Wall -Wextra '-DGW_SIM_MCU="$(MCU)"' -DF_CPU_HZ=$(F_CPU)UL -o $@ $< -lsimavr -lm
harness: $(BUILD)/gw_sim

# --- upload to a real UNO (optiboot, 115200 baud) ---
flash-cmd:
	@echo $(AVRDUDE)
flash: $(HEX)
	$(AVRDUDE)

clean:
	rm -rf $(BUILD)
