// Runs a libFuzzer target's LLVMFuzzerTestOneInput over the files named on the command line,
// without libFuzzer (any compiler): tools/fuzz-oracle-check replays a corpus through it. A
// FUZZ_CHECK that fails traps, so the exit status says whether every input held.
#include <cstdint>
#include <cstdio>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

int main(int argc, char** argv) {
  int run = 0;
  for (int i = 1; i < argc; ++i) {
    std::FILE* f = std::fopen(argv[i], "rb");
    if (f == nullptr) {
      std::fprintf(stderr, "standalone: cannot open %s\n", argv[i]);
      return 2;
    }
    std::vector<std::uint8_t> bytes;
    for (int c = std::fgetc(f); c != EOF; c = std::fgetc(f)) bytes.push_back(static_cast<std::uint8_t>(c));
    std::fclose(f);
    std::fprintf(stderr, "input %s\n", argv[i]);
    LLVMFuzzerTestOneInput(bytes.data(), bytes.size());
    ++run;
  }
  std::printf("standalone: %d inputs held\n", run);
  return 0;
}
