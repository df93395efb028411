/* cmd_quantize.c — `mola quantize` (not implemented yet: issue 7). */
#include "../ref/util.h"
#include "cli.h"

int cmd_quantize(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
