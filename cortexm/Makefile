# cortexm/Makefile — fixed/ (+ arch/) and the kernel-vector test program for three Cortex-M cores.
# Called by `make cortexm` (cortexm/run.sh builds, checks for float helpers, runs qemu).
#   make -f cortexm/Makefile CORE=m0plus|m4f|m7|m33|m55 [BUILD=build-cortexm]
# Targets per core: $(OUT)/libmola_fixed.a, $(OUT)/libmola_arch.a, $(OUT)/test.elf.
# fixed/ and arch/ are compiled with -mgeneral-regs-only (no float at compile time)
# on every core; the M0+ build is also soft-float so `nm -u` shows any helper.
CROSS   ?= arm-none-eabi-
CC      := $(CROSS)gcc
AR      := $(CROSS)ar
BUILD   ?= build-cortexm
CORE    ?= m0plus
OUT     := $(BUILD)/$(CORE)
# (an empty PYTHON in the environment counts as unset)
PYTHON  := $(or $(PYTHON),/usr/bin/python3)

CPU_m0plus := -mcpu=cortex-m0plus -mthumb -mfloat-abi=soft
CPU_m4f    := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
CPU_m7     := -mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16
# The Armv8-M cores: M33 (DSP extension: fixed/kernels_dsp.c) and M55 (integer Helium:
# fixed/kernels_mve.c).  -mgeneral-regs-only hides __ARM_FEATURE_MVE from the library's other
# files, so FX_TARGET_MVE tells their dispatchers (kernels_isa.h) that the core has it.
CPU_m33    := -mcpu=cortex-m33 -mthumb -mfloat-abi=hard -mfpu=fpv5-sp-d16
CPU_m55    := -mcpu=cortex-m55+nomve.fp -mthumb -mfloat-abi=hard -DFX_TARGET_MVE=1
CPU        := $(CPU_$(CORE))
# fixed/kernels_mve.c uses the vector registers, which -mgeneral-regs-only forbids: it is built
# with integer MVE and no FPU at all instead (+nofp: no floating-point instruction can be
# emitted; cortexm/run.sh, cortexm-nofloat-mve, proves it with objdump).  On the other cores it is empty.
VEC_m55    := -mcpu=cortex-m55+nofp
# The memory map of the generation / fuzz programs (the mps2 one otherwise).
GENLD_m33  := cortexm/link_gen_an505.ld
GENLD_m55  := cortexm/link_gen_an547.ld
GENLD      := $(or $(GENLD_$(CORE)),cortexm/link_gen.ld)
# The kernel-vector programs: link.ld's small map on the three v6-M / v7-M boards, the
# generation's map on the Armv8-M ones (their memory is elsewhere).
KLD        := $(or $(GENLD_$(CORE)),cortexm/link.ld)
OPT        ?= -O2
# MOLA_KERNELS=ref (make cortexm MOLA_KERNELS=ref passes it down): the _ref kernels everywhere
KDEF       := $(if $(filter ref,$(MOLA_KERNELS)),-DMOLA_KERNELS_REF,)
CFLAGS_LIB := -std=c99 $(OPT) -Wall -Wextra -Wno-unused-parameter -Wshadow -pedantic -ffunction-sections \
              -fdata-sections -mgeneral-regs-only $(CPU) $(KDEF)
CFLAGS_APP := -std=c99 $(OPT) -Wall -Wextra -ffunction-sections -fdata-sections $(CPU)
LDFLAGS    := $(CPU) -T $(KLD) --specs=nano.specs --specs=rdimon.specs \
              -Wl,--gc-sections -Wl,-Map=$(OUT)/test.map
# rdimon.specs links rdimon-crt0 (_start); link.ld puts our vector table first.

FIXED_OBJ := $(patsubst fixed/%.c,$(OUT)/fixed/%.o,$(wildcard fixed/*.c))
ARCH_OBJ  := $(patsubst arch/%.c,$(OUT)/arch/%.o,$(wildcard arch/*.c))

.PHONY: all
all: $(OUT)/test.elf

$(OUT)/fixed/%.o: fixed/%.c fixed/*.h fixed/*.inc arch/*.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_LIB) -Iarch -c $< -o $@
$(OUT)/fixed/kernels_mve.o: fixed/kernels_mve.c fixed/*.h arch/*.h
	@mkdir -p $(dir $@)
	$(CC) $(filter-out -mgeneral-regs-only,$(CFLAGS_LIB)) $(VEC_$(CORE)) -Iarch -c $< -o $@
$(OUT)/arch/%.o: arch/%.c arch/*.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_LIB) -c $< -o $@
$(OUT)/libmola_fixed.a: $(FIXED_OBJ)
	@rm -f $@
	$(AR) rcs $@ $^
$(OUT)/libmola_arch.a: $(ARCH_OBJ)
	@rm -f $@
	$(AR) rcs $@ $^

# The vectors as const C arrays (checked against the manifest's SHA-256).
$(BUILD)/fx_vectors_data.c: vectors/fixed/kernels/MANIFEST.tsv tools/fixed_vectors_to_c.py tools/c_literals.py
	@mkdir -p $(BUILD)
	$(PYTHON) tools/fixed_vectors_to_c.py vectors/fixed/kernels $@

$(OUT)/app/%.o: cortexm/%.c fixed/*.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -Ifixed -Iarch -c $< -o $@
$(OUT)/app/fx_vectors_data.o: $(BUILD)/fx_vectors_data.c fixed/fx_vectors.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -Ifixed -c $< -o $@

$(OUT)/test.elf: $(OUT)/app/startup.o $(OUT)/app/test_main.o $(OUT)/app/fx_vectors_data.o $(OUT)/libmola_fixed.a \
                 $(OUT)/libmola_arch.a $(KLD)
	$(CC) $(LDFLAGS) $(OUT)/app/startup.o $(OUT)/app/test_main.o $(OUT)/app/fx_vectors_data.o \
	      $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a -o $@

# `make conform-cortexm` (tests/cli_conform.sh, cortexm/conform.sh): the golden suite's fixed
# vectors with the report format of `mola conform` (cortexm/conform_main.c).
$(OUT)/conform.elf: $(OUT)/app/startup.o $(OUT)/app/conform_main.o $(OUT)/app/fx_vectors_data.o \
                    $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a $(KLD)
	$(CC) $(LDFLAGS) $(OUT)/app/startup.o $(OUT)/app/conform_main.o $(OUT)/app/fx_vectors_data.o \
	      $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a -o $@

# `make cortexm` (cortexm/run.sh): a whole guided generation of the bundled model from its
# flash arrays (cortexm/gen_main.c).  $(BUILD)/gen holds mola_q8.{h,c} (mola quantize --emit-c)
# and gen_input.c, written by cortexm/gen_data.sh; the memory map is cortexm/link_gen.ld.
GEN        := $(BUILD)/gen
LDFLAGS_GEN := $(CPU) -T $(GENLD) --specs=nano.specs --specs=rdimon.specs \
              -Wl,--gc-sections -Wl,-Map=$(OUT)/gen.map
$(OUT)/gen/gen_main.o: cortexm/gen_main.c cortexm/gen_input.h $(GEN)/mola_q8.h fixed/*.h arch/*.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -mgeneral-regs-only -Ifixed -Iarch -Icortexm -I$(GEN) -c $< -o $@
$(OUT)/gen/mola_q8.o: $(GEN)/mola_q8.c $(GEN)/mola_q8.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -I$(GEN) -c $< -o $@
$(OUT)/gen/gen_input.o: $(GEN)/gen_input.c cortexm/gen_input.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -Icortexm -c $< -o $@
$(OUT)/gen.elf: $(OUT)/app/startup.o $(OUT)/gen/gen_main.o $(OUT)/gen/mola_q8.o $(OUT)/gen/gen_input.o \
                $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a $(GENLD)
	$(CC) $(LDFLAGS_GEN) $(OUT)/app/startup.o $(OUT)/gen/gen_main.o $(OUT)/gen/mola_q8.o $(OUT)/gen/gen_input.o \
	      $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a -o $@

# `make conform-cortexm` (cortexm/conform.sh), second program: the pipeline-stage vectors of the
# integer engine (fixed.pipeline.* of vectors/MANIFEST.tsv, the small model) from flash, with the
# report lines of `mola conform --engine fixed` (cortexm/conform_pipeline.c); mps2 memory map.
# The two programs of this file's last parts are built -mgeneral-regs-only like the library:
# nothing enables the FPU (CPACR), and gcc moves int64 values through d registers otherwise.
$(BUILD)/fx_pipeline_data.c: vectors/MANIFEST.tsv tools/fixed_pipeline_to_c.py tools/c_literals.py
	@mkdir -p $(BUILD)
	$(PYTHON) tools/fixed_pipeline_to_c.py vectors fixed.pipeline. $@
$(OUT)/app/fx_pipeline_data.o: $(BUILD)/fx_pipeline_data.c cortexm/fx_pipeline.h fixed/fx_vectors.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -Ifixed -Icortexm -c $< -o $@
$(OUT)/app/conform_pipeline.o: cortexm/conform_pipeline.c cortexm/fx_pipeline.h fixed/*.h arch/*.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -mgeneral-regs-only -Ifixed -Iarch -Icortexm -c $< -o $@
$(OUT)/conform_pipeline.elf: $(OUT)/app/startup.o $(OUT)/app/conform_pipeline.o $(OUT)/app/fx_pipeline_data.o \
                             $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a $(GENLD)
	$(CC) $(CPU) -T $(GENLD) --specs=nano.specs --specs=rdimon.specs -Wl,--gc-sections \
	      -Wl,-Map=$(OUT)/conform_pipeline.map $(OUT)/app/startup.o $(OUT)/app/conform_pipeline.o \
	      $(OUT)/app/fx_pipeline_data.o $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a -o $@

# `make cortexm` (cortexm/run.sh): the s16 kernels of this build (DSP / MVE / portable C, as the
# dispatchers choose) against their _ref twins on drawn shapes and data (cortexm/fuzz_main.c);
# its buffers need the memory map of the generation (GENLD).  -mgeneral-regs-only as the other programs
# that move int64 values (nothing enables the FPU).
$(OUT)/app/fuzz_main.o: cortexm/fuzz_main.c fixed/*.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_APP) -mgeneral-regs-only -Ifixed -Iarch -c $< -o $@
$(OUT)/fuzz.elf: $(OUT)/app/startup.o $(OUT)/app/fuzz_main.o $(OUT)/libmola_fixed.a $(OUT)/libmola_arch.a \
                 $(GENLD)
	$(CC) $(CPU) -T $(GENLD) --specs=nano.specs --specs=rdimon.specs -Wl,--gc-sections \
	      -Wl,-Map=$(OUT)/fuzz.map $(OUT)/app/startup.o $(OUT)/app/fuzz_main.o $(OUT)/libmola_fixed.a \
	      $(OUT)/libmola_arch.a -o $@
