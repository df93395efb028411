/* cmd_render.c — `mola render` (not implemented yet: issue 3). */
#include "../ref/util.h"
#include "cli.h"

int cmd_render(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
