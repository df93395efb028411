/* cmd_train_vae.c — `mola train-vae` (not implemented yet: issue 4). */
#include "../ref/util.h"
#include "cli.h"

int cmd_train_vae(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
