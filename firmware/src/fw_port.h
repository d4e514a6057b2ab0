// Portability between the AVR build and the host unit tests: constant strings live in flash on
// the AVR (2 KB of RAM), in ordinary memory on the host. No Arduino headers here.
#ifndef ARMPENDANT_FW_PORT_H
#define ARMPENDANT_FW_PORT_H

#include <stdint.h>

#ifdef __AVR__
#include <avr/pgmspace.h>
#define FW_STR(s) PSTR(s)
#define FW_READ_BYTE(p) pgm_read_byte(p)
#else
#define FW_STR(s) (s)
#define FW_READ_BYTE(p) (*(const uint8_t*)(p))
#endif

#define FW_VERSION "0.1.0"
#define FW_PROTOCOL 1

#endif
