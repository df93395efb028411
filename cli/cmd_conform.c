/* cmd_conform.c — `mola conform` (not implemented yet: issue 8). */
#include "../ref/util.h"
#include "cli.h"

int cmd_conform(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
