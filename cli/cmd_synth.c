/* cmd_synth.c — `mola synth` (not implemented yet: issue 3). */
#include "../ref/util.h"
#include "cli.h"

int cmd_synth(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
