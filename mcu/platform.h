/* The thin platform layer under the MCU test scenario and the firmware
 * example: text out and a way to stop. semihost.c implements it for qemu
 * (and a debugger), host.c for a POSIX host, uart.c for the MPS2 board's
 * UART0 without a debugger. */
#ifndef SM_MCU_PLATFORM_H
#define SM_MCU_PLATFORM_H

/* Writes a NUL-terminated string to the console. */
void mcu_write(const char *text);

/* Ends the program with a status (0 = success); never returns. */
void mcu_exit(int status);

#include <stddef.h>
#include <stdint.h>

/* uart.c only: takes up to cap bytes the UART has received, without
 * waiting. Returns how many. */
size_t mcu_uart_read(uint8_t *buf, size_t cap);

#endif
