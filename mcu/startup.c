/* Reset and fault handling for a Cortex-M4F: the vector table, FPU on,
 * .data copied from flash, .bss zeroed, then main(). Our own, so the
 * image depends on nothing but the compiler and newlib's libc/libm. */
#include <stdint.h>
#include "platform.h"

extern uint32_t __data_start__, __data_end__, __data_load__;
extern uint32_t __bss_start__, __bss_end__, __stack_top__;

int main(void);
void Reset_Handler(void);
void Fault_Handler(void);

#define CPACR (*(volatile uint32_t *)0xE000ED88u)

void Reset_Handler(void)
{
    uint32_t *dst = &__data_start__;
    const uint32_t *src = &__data_load__;
    /* Full access to CP10/CP11 before the first float instruction. */
    CPACR |= 0xFu << 20;
    __asm__ volatile ("dsb\n\tisb" ::: "memory");
    while (dst < &__data_end__)
        *dst++ = *src++;
    for (dst = &__bss_start__; dst < &__bss_end__; dst++)
        *dst = 0;
    mcu_exit(main());
}

void Fault_Handler(void)
{
    mcu_write("fault: hard fault or unexpected exception\n");
    mcu_exit(3);
}

/* Initial stack pointer, then the handlers; everything unexpected is a
 * fault (the library uses no interrupts). */
typedef void (*vector)(void);
__attribute__((section(".isr_vector"), used))
static const struct {
    const uint32_t *stack_top;
    vector handler[15];
} vectors = {
    &__stack_top__,
    {Reset_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
     Fault_Handler, 0, 0, 0, 0, Fault_Handler, Fault_Handler, 0, Fault_Handler,
     Fault_Handler},
};
