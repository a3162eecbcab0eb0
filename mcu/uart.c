/* The platform layer over UART0 of the MPS2 boards (an ARM CMSDK APB
 * UART at 0x40004000), polled: what firmware without a debugger uses. */
#include <stdint.h>
#include "platform.h"

#define UART0_DATA  (*(volatile uint32_t *)0x40004000u)
#define UART0_STATE (*(volatile uint32_t *)0x40004004u)
#define UART0_CTRL  (*(volatile uint32_t *)0x40004008u)
#define UART0_BAUDDIV (*(volatile uint32_t *)0x40004010u)
#define STATE_TX_FULL 0x1u
#define STATE_RX_FULL 0x2u
#define CTRL_TX_RX_ENABLE 0x3u

/* 25 MHz peripheral clock / 115200 baud. */
#define BAUDDIV_115200 217u

static void uart_on(void)
{
    if ((UART0_CTRL & CTRL_TX_RX_ENABLE) != CTRL_TX_RX_ENABLE) {
        UART0_BAUDDIV = BAUDDIV_115200;
        UART0_CTRL = CTRL_TX_RX_ENABLE;
    }
}

void mcu_write(const char *text)
{
    uart_on();
    for (; *text != '\0'; text++) {
        while (UART0_STATE & STATE_TX_FULL)
            ;
        UART0_DATA = (uint8_t)*text;
    }
}

size_t mcu_uart_read(uint8_t *buf, size_t cap)
{
    size_t n = 0;
    uart_on();
    while (n < cap && (UART0_STATE & STATE_RX_FULL))
        buf[n++] = (uint8_t)UART0_DATA;
    return n;
}

void mcu_exit(int status)
{
    (void)status;
    for (;;)
        ;
}
