/* cmd_import.c — `mola import` (not implemented yet: issue 3). */
#include "../ref/util.h"
#include "cli.h"

int cmd_import(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
