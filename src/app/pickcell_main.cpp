#include <cstdio>

int main() {
  std::fprintf(stderr, "pickcell: no command given\n");
  return 2;
}
