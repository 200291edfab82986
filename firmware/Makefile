# Builds the sensor board's firmware (firmware/src) and its simavr harness (firmware/harness) into $(OUT).
OUT ?= ../build/firmware
MCU := atmega2560
F_CPU := 16000000UL
CC_AVR := avr-gcc
SRC := $(wildcard src/*.c)
HDR := $(wildcard src/*.h)
CFLAGS_AVR := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu11 -Wall -Wextra -Werror -ffunction-sections -fdata-sections
LDFLAGS_AVR := -Wl,--gc-sections

.PHONY: all
all: $(OUT)/snake_fsr_imu.hex $(OUT)/simboard

$(OUT)/snake_fsr_imu.elf: $(SRC) $(HDR) Makefile
	@mkdir -p $(OUT)
	$(CC_AVR) $(CFLAGS_AVR) $(LDFLAGS_AVR) -o $@ $(SRC)
	avr-size -C --mcu=$(MCU) $@ | grep -E "Program|Data" | tee $(OUT)/size.txt

$(OUT)/snake_fsr_imu.hex: $(OUT)/snake_fsr_imu.elf
	avr-objcopy -O ihex -R .eeprom $< $@

$(OUT)/simboard: harness/simboard.c Makefile
	@mkdir -p $(OUT)
	cc -O2 -std=gnu11 -Wall -Wextra -Werror -I/usr/include/simavr -o $@ $< -lsimavr -lelf -lutil -lm
