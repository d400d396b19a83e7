# The C example against the static library: `make -C examples/c run` from
# the repository root builds the library (cargo), the example (cc) and runs
# it. CC, CFLAGS and the target dir (CARGO_TARGET_DIR) may be overridden.
ROOT := $(abspath ../..)
CARGO_TARGET_DIR ?= $(ROOT)/target
CC ?= cc
CFLAGS ?= -O2 -std=c99 -Wall -Wextra -pedantic
LIB := $(CARGO_TARGET_DIR)/release/libsimd_sph_c.a

sedov: sedov.c $(ROOT)/capi/include/simd_sph.h $(LIB)
	$(CC) $(CFLAGS) -I$(ROOT)/capi/include -o $@ sedov.c $(LIB) -lm -lpthread -ldl

$(LIB): FORCE
	cargo build --release -p simd-sph-capi --manifest-path $(ROOT)/Cargo.toml

run: sedov
	./sedov

clean:
	rm -f sedov

.PHONY: run clean FORCE
FORCE:
