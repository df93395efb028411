/* plat_print.c — plat_printf on top of any channel's plat_write (cortexm/platform.h).
 * vsnprintf into a static buffer: no FILE, no stdio buffer, so no malloc; the heap
 * of the device programs is empty (see _sbrk below).  C99. */
#include <stdarg.h>
#include <stdio.h>

#include "platform.h"

int plat_printf(const char *fmt, ...)
{
    static char buf[512];
    va_list ap;
    va_start(ap, fmt);
    const int n = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n < 0) return n;
    plat_write(buf, (size_t)n < sizeof buf ? (size_t)n : sizeof buf - 1);
    return n;
}

#if defined(__arm__) && !defined(__PICOLIBC__)
/* newlib's vsnprintf links _sbrk_r (a growing string would realloc; a fixed buffer
 * never does).  No heap: every allocation fails instead of growing into the stack. */
#include <errno.h>
void *_sbrk(ptrdiff_t incr);
void *_sbrk(ptrdiff_t incr)
{
    (void)incr;
    errno = ENOMEM;
    return (void *)-1;
}
#endif
