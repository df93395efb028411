/* cmd_decode.c — `mola decode` (not implemented yet: issue 2). */
#include "../ref/util.h"
#include "cli.h"

int cmd_decode(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
