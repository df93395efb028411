/* cmd_encode.c — `mola encode` (not implemented yet: issue 2). */
#include "../ref/util.h"
#include "cli.h"

int cmd_encode(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
