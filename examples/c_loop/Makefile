# Build the fixed-step loop example against the generated compensator.
#
#   make MODEL=path/to/model.ptk      # export that model and build ./loop
#   make demo-model && make           # or try it with an untrained 2x64 LSTM
#   ./loop
#
# One-line equivalent:  cc -O2 -std=c99 -march=native -Ibuild main.c build/pzcomp.c -lm -o loop

MODEL ?= model.ptk
DTYPE ?= float32
CC ?= cc
CFLAGS ?= -O2 -std=c99 -Wall -Wextra -Werror -march=native
PYTHON ?= python

loop: main.c build/pzcomp.c
	$(CC) $(CFLAGS) -Ibuild main.c build/pzcomp.c -lm -o $@

build/pzcomp.c: $(MODEL)
	piezotrack export --model $(MODEL) --format c --dtype $(DTYPE) --out build

demo-model:
	$(PYTHON) -c "from piezotrack.deploy.bench import untrained_model; \
	from piezotrack.learn.model_file import save_model; \
	save_model('$(MODEL)', untrained_model('lstm'))"

clean:
	rm -rf build loop

.PHONY: demo-model clean
