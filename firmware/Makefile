# armpendant UNO firmware: avr-gcc against Debian's arduino-core-avr, no IDE, no arduino-mk.
#   make            build build/armpendant.elf/.hex, print flash and RAM use, fail if too big
#   make host-test  build and run the doctest unit tests on the host (ASan + UBSan)
#   make bridge     build the simavr bridge (build/simavr_bridge)
#   make flash PORT=/dev/ttyACM0   upload with avrdude (Optiboot, 115200)
#   make config     regenerate src/robot_config.h from the robot file
# BAUD=9600 builds for an HC-05 left at its factory rate.
# TEST_HOOKS=1 builds the emulator-test variant into build-test/ (a `$W` command that hangs the
# loop, for the watchdog test); it can never be flashed or written over build/.

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
CORE := $(ARDUINO_AVR)/cores/arduino
VARIANT := $(ARDUINO_AVR)/variants/standard
ifeq ($(TEST_HOOKS),1)
BUILD ?= build-test
ifeq ($(filter build build/,$(BUILD)),$(BUILD))
$(error TEST_HOOKS=1 must not build into $(BUILD)/, the shipped firmware's directory)
endif
HOOK_DEFS := -DARM_TEST_HOOKS
endif
BUILD ?= build
BAUD ?= 115200
PORT ?= /dev/ttyACM0
# gen_config.py loads the robot file through kinematics (needs numpy): the project's venv
PYTHON ?= $(if $(wildcard ../.venv/bin/python),../.venv/bin/python,python3)
MCU := atmega328p
FLASH_BYTES := 32256   # 32 KB minus the 512-byte Optiboot bootloader
RAM_BYTES := 2048
FLASH_MAX_PCT := 80
RAM_MAX_PCT := 75

CC := avr-gcc
CXX := avr-g++
OBJCOPY := avr-objcopy
AVRSIZE := avr-size
# Debian's gcc-avr does not define DECIMAL_DIG the way the core's headers expect.
DEFS := -mmcu=$(MCU) -DF_CPU=16000000L -DARDUINO=10819 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
        -DDECIMAL_DIG=__DECIMAL_DIG__ -DARM_BAUD=$(BAUD) $(HOOK_DEFS)
OPT := -Os -ffunction-sections -fdata-sections -flto -fno-fat-lto-objects
INC := -I$(CORE) -I$(VARIANT) -Isrc
CFLAGS := $(DEFS) $(OPT) $(INC) -std=gnu11 -w
CXXCORE := $(DEFS) $(OPT) $(INC) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics \
           -fpermissive -w
CXXFLAGS := $(DEFS) $(OPT) $(INC) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics \
            -fno-rtti -Wall -Wextra -Werror
LDFLAGS := -mmcu=$(MCU) -Os -flto -fuse-linker-plugin -Wl,--gc-sections
# V=1 shows the full commands
Q := $(if $(V),,@)

SRC := src/arm.cpp src/motion.cpp src/settings.cpp src/textio.cpp src/servo_pulses.cpp \
       src/uart.cpp src/main_avr.cpp
PORTABLE := src/arm.cpp src/motion.cpp src/settings.cpp src/textio.cpp
HEADERS := $(wildcard src/*.h)
CORE_C := $(wildcard $(CORE)/*.c)
CORE_CPP := $(wildcard $(CORE)/*.cpp)
CORE_S := $(wildcard $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S))
OBJ := $(patsubst src/%.cpp,$(BUILD)/fw/%.o,$(SRC))

ELF := $(BUILD)/armpendant.elf
HEX := $(BUILD)/armpendant.hex

.PHONY: all size host-test bridge flash config check-config clean
all: $(HEX) size

$(BUILD)/core/%.c.o: $(CORE)/%.c
	@mkdir -p $(@D)
	@echo '  CC      $@'
	$(Q)$(CC) $(CFLAGS) -c $< -o $@
$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(@D)
	@echo '  CXX     $@'
	$(Q)$(CXX) $(CXXCORE) -c $< -o $@
$(BUILD)/core/%.S.o: $(CORE)/%.S
	@mkdir -p $(@D)
	@echo '  AS      $@'
	$(Q)$(CC) $(DEFS) $(INC) -x assembler-with-cpp -c $< -o $@
$(BUILD)/core.a: $(CORE_OBJ)
	$(Q)rm -f $@
	$(Q)avr-gcc-ar rcs $@ $^

$(BUILD)/fw/%.o: src/%.cpp $(HEADERS)
	@mkdir -p $(@D)
	@echo '  CXX     $@'
	$(Q)$(CXX) $(CXXFLAGS) -c $< -o $@

$(ELF): $(OBJ) $(BUILD)/core.a
	@echo '  LD      $@'
	$(Q)$(CC) $(LDFLAGS) $(OBJ) $(BUILD)/core.a -lm -o $@
$(HEX): $(ELF)
	$(Q)$(OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = .text + .data (the initialised data is stored in flash too); RAM = .data + .bss + .noinit.
size: $(ELF)
	@$(AVRSIZE) -A $(ELF) | awk -v fmax=$(FLASH_BYTES) -v rmax=$(RAM_BYTES) \
	  -v fpct=$(FLASH_MAX_PCT) -v rpct=$(RAM_MAX_PCT) ' \
	  $$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b+=$$2} $$1==".noinit"{b+=$$2} \
	  END { f=t+d; r=d+b; \
	    printf "flash: %d of %d bytes (%.1f %%), RAM: %d of %d bytes (%.1f %%)\n", \
	      f, fmax, 100*f/fmax, r, rmax, 100*r/rmax; \
	    if (100*f > fpct*fmax) { print "flash use above " fpct " %"; exit 1 } \
	    if (100*r > rpct*rmax) { print "RAM use above " rpct " %"; exit 1 } }'

# ---- host unit tests (the portable parser/motion code under ASan + UBSan) ----
HOSTCXX ?= g++
HOSTFLAGS := -std=c++17 -g -O1 -Wall -Wextra -Werror -Isrc -fsanitize=address,undefined \
             -fno-sanitize-recover=all -fno-omit-frame-pointer
HOST_TESTS := $(wildcard host/*.cpp)
HOST_BIN := $(BUILD)/host/unit_tests

$(HOST_BIN): $(HOST_TESTS) $(PORTABLE) $(HEADERS) $(wildcard host/*.h)
	@mkdir -p $(@D)
	@echo '  HOSTCXX $@'
	$(Q)$(HOSTCXX) $(HOSTFLAGS) $(HOST_TESTS) $(PORTABLE) -o $@
host-test: $(HOST_BIN)
	$(HOST_BIN)

# ---- simavr bridge ----
BRIDGE := $(BUILD)/simavr_bridge
$(BRIDGE): sim/bridge.c
	@mkdir -p $(@D)
	@echo '  CC      $@'
	$(Q)cc -std=gnu11 -O2 -Wall -Wextra -Werror -I/usr/include/simavr $< -o $@ -lsimavr -lutil
bridge: $(BRIDGE)

flash: $(HEX)
	$(if $(HOOK_DEFS),$(error TEST_HOOKS=1 firmware is for the emulator only, never a board))
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 115200 -D -U flash:w:$(HEX):i

config:
	$(PYTHON) gen_config.py
check-config:
	$(PYTHON) gen_config.py --check

clean:
	rm -rf $(BUILD) build-test
