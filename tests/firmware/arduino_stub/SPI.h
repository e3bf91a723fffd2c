// Minimal stand-ins for the Arduino SAM core's Arduino.h and SPI.h (the declarations the sketch
// uses, with the SAM core's signatures), so the test suite can compile-check the sketch
// for Cortex-M3 without the Arduino toolchain. Not for building firmware.
#pragma once
#include <stdint.h>
#include <stddef.h>
#define F_CPU 84000000L
#define OUTPUT 1
#define INPUT_PULLUP 2
#define HIGH 1
#define LOW 0
#define MSBFIRST 1
#define SPI_MODE3 3
void pinMode(uint32_t, uint32_t); void digitalWrite(uint32_t, uint32_t); int digitalRead(uint32_t);
uint32_t micros(); void delayMicroseconds(uint32_t);
struct SPISettings { SPISettings(uint32_t, int, int) {} };
struct SPIClass { void begin(); void beginTransaction(SPISettings); uint8_t transfer(uint8_t); void endTransaction(); };
extern SPIClass SPI;
struct Serial_ { void begin(uint32_t); explicit operator bool(); int available(); int read(); size_t write(const uint8_t*, size_t); };
extern Serial_ SerialUSB;
