# cholmod_replay against Debian's SuiteSparse 5.12 (libsuitesparse-dev).
CC ?= cc
CFLAGS ?= -O2 -Wall -Wextra
CPPFLAGS += -I/usr/include/suitesparse
LDLIBS += -lcholmod -lsuitesparseconfig -lm -ldl

cholmod_replay: cholmod_replay.c
	$(CC) $(CPPFLAGS) $(CFLAGS) -o $@ $< $(LDLIBS)

clean:
	rm -f cholmod_replay
.PHONY: clean
