// OctoMap baseline for `occmap bench --octomap`: inserts the same scans with
// OctoMap's own per-scan update (OcTree::insertPointCloud) at the same
// resolution, defaults and max range, and reports the time and the map size.
// Input (little endian): f64 resolution, f64 max_range, u32 scans; per scan:
// f64 origin[3], u32 n, then n x f64 point[3].
#include <octomap/octomap.h>
#include <chrono>
#include <cstdio>
#include <cstdint>
#include <vector>

template <class T> static bool get(FILE* f, T& v) { return fread(&v, sizeof v, 1, f) == 1; }

int main(int argc, char** argv) {
  if (argc < 2) { fprintf(stderr, "usage: %s RAYS [OUT.bt]\n", argv[0]); return 2; }
  FILE* f = fopen(argv[1], "rb");
  if (!f) { perror(argv[1]); return 2; }
  double res, max_range; uint32_t scans;
  if (!get(f, res) || !get(f, max_range) || !get(f, scans)) { fprintf(stderr, "bad header\n"); return 2; }
  std::vector<octomap::point3d> origins;
  std::vector<octomap::Pointcloud> clouds(scans);
  uint64_t rays = 0;
  for (uint32_t s = 0; s < scans; ++s) {
    double o[3]; uint32_t n;
    if (!get(f, o) || !get(f, n)) { fprintf(stderr, "truncated at scan %u\n", s); return 2; }
    origins.emplace_back(o[0], o[1], o[2]);
    clouds[s].reserve(n);
    for (uint32_t i = 0; i < n; ++i) {
      double p[3];
      if (!get(f, p)) { fprintf(stderr, "truncated in scan %u\n", s); return 2; }
      clouds[s].push_back(p[0], p[1], p[2]);
    }
    rays += n;
  }
  fclose(f);
  octomap::OcTree tree(res);  // defaults: p_hit 0.7, p_miss 0.4, clamp 0.1192..0.971
  auto t0 = std::chrono::steady_clock::now();
  for (uint32_t s = 0; s < scans; ++s) tree.insertPointCloud(clouds[s], origins[s], max_range);
  auto t1 = std::chrono::steady_clock::now();
  size_t leaves = 0, occupied = 0;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    // Count finest-level cells so the number compares with occmap's cells.
    size_t cells = size_t(1) << (3 * (tree.getTreeDepth() - it.getDepth()));
    leaves += cells;
    if (tree.isNodeOccupied(*it)) occupied += cells;
  }
  if (argc > 2) tree.writeBinary(argv[2]);
  printf("{\"seconds\": %.6f, \"rays\": %llu, \"known_cells\": %zu, \"occupied_cells\": %zu, \"memory_bytes\": %zu, \"nodes\": %zu}\n",
         std::chrono::duration<double>(t1 - t0).count(), (unsigned long long)rays, leaves, occupied,
         tree.memoryUsage(), tree.size());
  return 0;
}
