// Bonxai baseline for benches/vs_octomap.sh (built only when BONXAI_DIR names
// a Bonxai checkout; Bonxai is not packaged, so it is never part of the
// build): maps the same OctoMap scan graph with Bonxai's ProbabilisticMap at
// the same resolution, max range and hit/miss/clamp values, one thread, and
// prints the mapping time (the inserts only, like graph2tree's "time to
// insert scans"), the voxel counts and the peak RSS on one line.
//
//   bonxai_baseline SCANS.graph RES MAX_RANGE P_HIT P_MISS CLAMP_MIN CLAMP_MAX
#include <octomap/octomap.h>
#include <bonxai_map/probabilistic_map.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sys/resource.h>

int main(int argc, char** argv) {
  if (argc != 8) {
    std::fprintf(stderr, "usage: %s SCANS.graph RES MAX_RANGE P_HIT P_MISS CLAMP_MIN CLAMP_MAX\n", argv[0]);
    return 2;
  }
  const double res = std::atof(argv[2]), max_range = std::atof(argv[3]);
  octomap::ScanGraph graph;
  if (!graph.readBinary(argv[1])) {
    std::fprintf(stderr, "%s: not an OctoMap scan graph\n", argv[1]);
    return 2;
  }
  // The points in the world frame, as graph2tree inserts them.
  std::vector<std::vector<Eigen::Vector3d>> clouds;
  std::vector<Eigen::Vector3d> origins;
  size_t rays = 0;
  for (const octomap::ScanNode* node : graph) {
    std::vector<Eigen::Vector3d> cloud;
    cloud.reserve(node->scan->size());
    for (size_t i = 0; i < node->scan->size(); ++i) {
      const octomap::point3d p = node->pose.transform((*node->scan)[i]);
      cloud.emplace_back(p.x(), p.y(), p.z());
    }
    rays += cloud.size();
    const octomap::point3d o = node->pose.trans();
    origins.emplace_back(o.x(), o.y(), o.z());
    clouds.push_back(std::move(cloud));
  }
  using Map = Bonxai::ProbabilisticMap;
  Map map(res);
  Map::Options options;
  options.prob_hit_log = Map::logods(std::atof(argv[4]));
  options.prob_miss_log = Map::logods(std::atof(argv[5]));
  options.clamp_min_log = Map::logods(std::atof(argv[6]));
  options.clamp_max_log = Map::logods(std::atof(argv[7]));
  map.setOptions(options);
  const auto start = std::chrono::steady_clock::now();
  for (size_t i = 0; i < clouds.size(); ++i) map.insertPointCloud(clouds[i], origins[i], max_range);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::vector<Bonxai::CoordT> occupied, free;
  map.getOccupiedVoxels(occupied);
  map.getFreeVoxels(free);
  struct rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  std::printf("bonxai seconds %.4f rays %zu occupied %zu free %zu peak_rss_kib %ld\n", seconds, rays,
              occupied.size(), free.size(), usage.ru_maxrss);
  return 0;
}
