/* The platform layer over ARM semihosting: qemu's
 * -semihosting-config enable=on,target=native, or a debug probe. Without
 * a debugger attached a semihosting call faults, so firmware for a
 * board uses its own platform layer instead. */
#include <stdint.h>
#include "platform.h"

#define SYS_WRITE0 0x04
#define SYS_EXIT   0x18
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u
#define ADP_STOPPED_RUNTIME_ERROR    0x20023u

static uint32_t semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile ("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void mcu_write(const char *text)
{
    (void)semihost(SYS_WRITE0, text);
}

void mcu_exit(int status)
{
    /* On 32-bit ARM the argument is the reason itself; qemu exits 0 for
     * "application exit" and 1 for anything else. */
    (void)semihost(SYS_EXIT, (const void *)(uintptr_t)(status == 0
        ? ADP_STOPPED_APPLICATION_EXIT : ADP_STOPPED_RUNTIME_ERROR));
    for (;;)
        ;
}
