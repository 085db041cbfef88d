# modelcap: the two commands of the README, and a few more.
#   make demo   install what is missing, build, run the main job on the bundled data
#   make test   install what is missing, build, run the whole suite
BUILD_DIR ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure build test demo bench format clean

all: build

deps:
	@tools/install-deps.sh

deps-test:
	@tools/install-deps.sh --with-test-tools

configure: deps
	@cmake -S . -B $(BUILD_DIR) -G Ninja $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD_DIR) -j $(JOBS)

test: deps-test build
	@cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS) $(CTEST_FLAGS)

demo: build
	@tools/demo.sh $(BUILD_DIR)

bench: build
	@tools/bench.sh $(BUILD_DIR)

format:
	@git ls-files '*.cpp' '*.hpp' | xargs clang-format -i

clean:
	@rm -rf $(BUILD_DIR)

# Sample bags in bags/ (docs/capture-folder.md): what modelcap-camera publishes for a still
# 4-view capture (PNG) and for 100 frames of the arm raise (JPEG), with ground truth.
.PHONY: sample-bags
sample-bags: build
	@$(BUILD_DIR)/bin/modelcap studio bag --out bags/studio_still.mcap --param source=studio \
	  --param subject=1 --param size=640x480 --param encoding=png
	@$(BUILD_DIR)/bin/modelcap studio bag --out bags/studio_arm_raise.mcap --param source=studio \
	  --param subject=1 --param motion=arm-raise --param frames=100 --param size=640x480 \
	  --param encoding=jpeg --param jpeg_quality=85
