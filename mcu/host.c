/* The platform layer on a POSIX host: the same scenario, stdout and exit. */
#include <stdio.h>
#include <stdlib.h>
#include "platform.h"

void mcu_write(const char *text)
{
    fputs(text, stdout);
}

void mcu_exit(int status)
{
    fflush(stdout);
    exit(status);
}
