// OctoMap's side of occmap's .bt and .ot tests: reads trees with OctoMap's
// own readers (OcTree::readBinary for .bt, AbstractOcTree::read for .ot) and
// reports what it finds; builds a full tree from a scan graph as graph2tree
// does and writes it as .ot.
//   bt_check info A.bt|A.ot          JSON: nodes, leaves, occupied volume
//   bt_check leaves A.bt|A.ot        one line per leaf: key_x key_y key_z depth occupied log_odds
//   bt_check compare A B             JSON: finest-level cells that agree / differ / are in one only
//   bt_check map-ot G.graph RES OUT.ot   insertPointCloud per node (max range unlimited), write()
#include <octomap/octomap.h>
#include <cstdio>
#include <cstring>
#include <memory>

using namespace octomap;

static std::unique_ptr<OcTree> load(const char* path) {
  size_t n = strlen(path);
  if (n > 3 && !strcmp(path + n - 3, ".ot")) {
    AbstractOcTree* a = AbstractOcTree::read(path);
    OcTree* t = dynamic_cast<OcTree*>(a);
    if (!t) { fprintf(stderr, "OctoMap could not read %s as an OcTree\n", path); exit(3); }
    return std::unique_ptr<OcTree>(t);
  }
  auto t = std::make_unique<OcTree>(0.1);
  if (!t->readBinary(path)) { fprintf(stderr, "OctoMap could not read %s\n", path); exit(3); }
  return t;
}

// Visits every finest-level cell of every leaf of `a`, looked up in `b`.
static void walk(const OcTree& a, const OcTree& b, size_t& agree, size_t& differ, size_t& only) {
  unsigned depth = a.getTreeDepth();
  for (auto it = a.begin_leafs(), end = a.end_leafs(); it != end; ++it) {
    OcTreeKey k = it.getKey();
    unsigned edge = 1u << (depth - it.getDepth());
    // The leaf's key is its centre at its depth; its min corner clears the low bits.
    unsigned mask = ~(edge - 1);
    bool occ = a.isNodeOccupied(*it);
    for (unsigned z = 0; z < edge; ++z)
      for (unsigned y = 0; y < edge; ++y)
        for (unsigned x = 0; x < edge; ++x) {
          OcTreeKey c((k[0] & mask) + x, (k[1] & mask) + y, (k[2] & mask) + z);
          const OcTreeNode* n = b.search(c);
          if (!n) ++only;
          else if (b.isNodeOccupied(n) == occ) ++agree;
          else ++differ;
        }
  }
}

int main(int argc, char** argv) {
  if (argc < 3) { fprintf(stderr, "usage: bt_check info|leaves|compare A.bt [B.bt]\n"); return 2; }
  if (!strcmp(argv[1], "info")) {
    auto t = load(argv[2]);
    size_t occ = 0, fr = 0;
    double vol = 0;
    for (auto it = t->begin_leafs(), end = t->end_leafs(); it != end; ++it) {
      double s = it.getSize();
      if (t->isNodeOccupied(*it)) { ++occ; vol += s * s * s; } else ++fr;
    }
    printf("{\"nodes\": %zu, \"occupied_leaves\": %zu, \"free_leaves\": %zu, \"occupied_volume_m3\": %.9f, \"resolution\": %.17g}\n",
           t->size(), occ, fr, vol, t->getResolution());
  } else if (!strcmp(argv[1], "leaves")) {
    auto t = load(argv[2]);
    unsigned depth = t->getTreeDepth();
    for (auto it = t->begin_leafs(), end = t->end_leafs(); it != end; ++it) {
      OcTreeKey k = it.getKey();
      unsigned mask = ~((1u << (depth - it.getDepth())) - 1);
      printf("%u %u %u %u %d %.9g\n", k[0] & mask, k[1] & mask, k[2] & mask, it.getDepth(),
             t->isNodeOccupied(*it) ? 1 : 0, it->getLogOdds());
    }
  } else if (!strcmp(argv[1], "compare") && argc > 3) {
    auto a = load(argv[2]);
    auto b = load(argv[3]);
    size_t agree = 0, differ = 0, only_a = 0, agree_b = 0, differ_b = 0, only_b = 0;
    walk(*a, *b, agree, differ, only_a);
    walk(*b, *a, agree_b, differ_b, only_b);
    printf("{\"agree\": %zu, \"differ\": %zu, \"only_a\": %zu, \"only_b\": %zu}\n", agree, differ, only_a, only_b);
  } else if (!strcmp(argv[1], "map-ot") && argc > 4) {
    ScanGraph g;
    if (!g.readBinary(argv[2])) { fprintf(stderr, "OctoMap could not read %s\n", argv[2]); return 3; }
    OcTree t(atof(argv[3]));
    for (ScanGraph::iterator it = g.begin(); it != g.end(); ++it)
      t.insertPointCloud(**it, -1.0);  // as graph2tree: the node pose places scan and sensor
    if (!t.write(argv[4])) { fprintf(stderr, "could not write %s\n", argv[4]); return 3; }
    printf("{\"nodes\": %zu}\n", t.size());
  } else {
    fprintf(stderr, "unknown mode %s\n", argv[1]);
    return 2;
  }
  return 0;
}
