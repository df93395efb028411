/* cmd_denoise.c — `mola denoise` (not implemented yet: issue 2). */
#include "../ref/util.h"
#include "cli.h"

int cmd_denoise(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
