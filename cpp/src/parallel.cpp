// Partitioned remeshing on threads (issue 18): ParMmg's scheme, the serial loop reused.
//
// 1. The input is cut into parts of equal predicted output (its triangles in the Hilbert
//    order of their centroids, CGAL's hilbert_sort, cut by the running sum of
//    area * sqrt(det M)); a vertex where a part's triangles would meet only at a point
//    (two fans) takes its whole star into one part.
// 2. Every part is remeshed by the serial loop (adapt.cpp run_loop) on a thread of its
//    own, the edges where it was cut from the mesh frozen (never split, swapped or
//    collapsed, their ends never moved: geometry.complete = false), so the parts stay
//    conforming and are merged by the ids of their frozen vertices.
// 3. The zone of the triangles within kZoneRings vertex rings of those cuts (one part per
//    connected piece) is remeshed the same way, its own border frozen: no cut survives,
//    and the border lies in mesh already adapted.
// The result depends on the number of parts, never on the threads or their scheduling:
// parts are built, remeshed and merged in a fixed order. The constrained edges and labels
// of a geometry travel with the parts; without one, the straight boundary segments the
// serial core derives are computed once on the whole mesh and given to every part.
#include <CGAL/Spatial_sort_traits_adapter_2.h>
#include <CGAL/hilbert_sort.h>
#include <CGAL/property_map.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <climits>
#include <cstring>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <numeric>
#include <thread>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "anisoadapt/partition.hpp"
#include "driver.hpp"
#include "relocate.hpp"
#include "operations.hpp"
#include "threads.hpp"

namespace anisoadapt {
namespace {

constexpr int kZoneRings = 3;
constexpr int kPinchRounds = 20;
constexpr double kCutPieces = 4.0;
constexpr double kUnitArea = 0.43301270189221932;  // the unit equilateral triangle's

using Tri = std::array<int64_t, 3>;
using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A mesh between the steps: arrays, labels (empty: none), every constrained edge (its
// edge key -> curve).
struct Work {
  MeshArrays m;
  std::vector<int64_t> labels;
  std::unordered_map<uint64_t, int64_t> constrained;
};

int index_in(const Tri& t, int64_t v) { return t[0] == v ? 0 : t[1] == v ? 1 : 2; }

// nb[t][k]: the triangle across the edge opposite to vertex k of t (-1: boundary),
// found on first use (a zone touches a small part of a large mesh).
class Adjacency {
 public:
  // (nb_ left uninitialised: only the rows filled are read, so a zone's pages of a large
  // mesh are the only ones touched)
  Adjacency(const std::vector<Tri>& t, const Incidence& s)
      : t_(t), s_(s), nb_(new Tri[t.size()]), done_(t.size(), 0) {}
  const Tri& operator[](int64_t i) const {
    if (!done_[i]) fill(i);
    return nb_[i];
  }

 private:
  void fill(int64_t i) const {
    for (int k = 0; k < 3; ++k) {
      const int64_t a = t_[i][ccw(k)], b = t_[i][cw(k)];
      int64_t found = -1;
      for (int64_t j = s_.start[a]; j < s_.start[a + 1] && found < 0; ++j) {
        const int64_t u = s_.tri[j];
        if (u != i && (t_[u][0] == b || t_[u][1] == b || t_[u][2] == b)) found = u;
      }
      nb_[i][k] = found;
    }
    done_[i] = 1;
  }
  const std::vector<Tri>& t_;
  const Incidence& s_;
  std::unique_ptr<Tri[]> nb_;
  mutable std::vector<char> done_;
};

// The number of triangles the metric asks for on triangle i (its area in the mean of its
// vertices' sqrt(det M), over the unit triangle's).
double predicted(const MeshArrays& m, size_t i) {
  const Tri& x = m.triangles[i];
  const Vec2 a = m.points[x[0]], b = m.points[x[1]], c = m.points[x[2]];
  double d = 0.0;
  for (int k = 0; k < 3; ++k) d += std::sqrt(std::max(0.0, det(m.metric[x[k]])));
  return 0.5 * std::abs(cross(b - a, c - a)) * d / 3.0 / kUnitArea;
}

int resolve_threads(const RemeshOptions& opts) {
  if (opts.threads > 0) return opts.threads;
  return std::max(1u, std::thread::hardware_concurrency());
}

// Part of each triangle: Hilbert order of the centroids, cut into `parts` runs of equal
// weight (`weights`: the predicted output of each triangle, summing to `total`).
std::vector<int> hilbert_parts(const MeshArrays& m, std::vector<double> w, double total, int parts) {
  const size_t nt = m.triangles.size();
  std::vector<Point> centroid(nt);
  for (size_t i = 0; i < nt; ++i) {
    const Tri& x = m.triangles[i];
    const Vec2 c = (1.0 / 3.0) * (m.points[x[0]] + m.points[x[1]] + m.points[x[2]]);
    centroid[i] = Point(c.x, c.y);
  }
  if (!(total > 0.0)) std::fill(w.begin(), w.end(), 1.0), total = (double)nt;
  std::vector<std::size_t> order(nt);
  std::iota(order.begin(), order.end(), 0);
  using Traits = CGAL::Spatial_sort_traits_adapter_2<Kernel, CGAL::Pointer_property_map<Point>::type>;
  CGAL::hilbert_sort(order.begin(), order.end(), Traits(CGAL::make_property_map(centroid)));
  std::vector<int> part(nt);
  double acc = 0.0;
  for (std::size_t i : order) {
    part[i] = std::min(parts - 1, (int)(parts * (acc + 0.5 * w[i]) / total));
    acc += w[i];
  }
  return part;
}

// mixed[v]: v's triangles are not all of one part (only such a vertex can end a cut or
// be pinched).
std::vector<char> mixed_vertices(const Incidence& s, const std::vector<int>& part) {
  std::vector<char> mixed(s.start.size() - 1, 0);
  for (size_t v = 0; v + 1 < s.start.size(); ++v)
    for (int64_t j = s.start[v] + 1; j < s.start[v + 1] && !mixed[v]; ++j)
      mixed[v] = part[s.tri[j]] != part[s.tri[s.start[v]]];
  return mixed;
}

// Gives the whole star of a vertex to one part wherever a part's triangles around it form
// more than one fan (a part's mesh must be manifold); false if that has not settled
// after kPinchRounds sweeps. Triangles of part -1 are not remeshed and may be taken.
bool fix_pinches(const std::vector<Tri>& t, const Incidence& s, const Adjacency& nb, std::vector<int>& part) {
  std::vector<std::pair<int, int>> starts;  // (part, fans starting at the vertex)
  const std::vector<char> mixed = mixed_vertices(s, part);
  std::vector<int64_t> todo, next;
  for (size_t v = 0; v < mixed.size(); ++v)
    if (mixed[v]) todo.push_back((int64_t)v);
  for (int round = 0; round < kPinchRounds; ++round) {
    next.clear();
    for (int64_t v : todo) {
      starts.clear();
      for (int64_t j = s.start[v]; j < s.start[v + 1]; ++j) {
        const int64_t u = s.tri[j];
        const int p = part[u];
        if (p < 0) continue;
        // a fan of p starts at u if the triangle across u's edge (v, next) is not p's
        const int64_t o = nb[u][cw(index_in(t[u], v))];
        const int start = o < 0 || part[o] != p;
        auto it = std::find_if(starts.begin(), starts.end(), [p](const auto& e) { return e.first == p; });
        if (it == starts.end()) starts.push_back({p, start});
        else it->second += start;
      }
      int pinched = INT_MAX;
      for (const auto& [p, n] : starts)
        if (n > 1) pinched = std::min(pinched, p);
      if (pinched == INT_MAX) continue;
      for (int64_t j = s.start[v]; j < s.start[v + 1]; ++j) {  // its neighbours may now be pinched
        part[s.tri[j]] = pinched;
        for (int64_t x : t[s.tri[j]]) next.push_back(x);
      }
    }
    if (next.empty()) return true;
    std::sort(next.begin(), next.end());
    next.erase(std::unique(next.begin(), next.end()), next.end());
    todo.swap(next);
  }
  return false;
}

// One part: what its remesh takes and gives, and where it sits in the work mesh.
struct Part {
  PartInput in;
  PartResult out;
  std::vector<int64_t> global;  // local input vertex -> vertex of the work mesh
  std::vector<uint64_t> owned;  // the work's constrained edges listed in the part
  double weight = 0.0;          // its predicted output triangles
  bool done = false;
  std::exception_ptr error;
};

// The parts of `w` (part[t] for each triangle, -1: stays as it is), numbered 0..count-1.
// cut[v] is set for the vertices on an edge between two parts (or a part and the rest);
// `cut_edges` receives those edges once each.
std::vector<Part> build_parts(const Work& w, const Adjacency& nb, const std::vector<char>& mixed,
                              const std::vector<int>& part, int count, const std::vector<Curve>& curves,
                              long long max_vertices, std::vector<char>& cut,
                              std::vector<std::array<int64_t, 2>>& cut_edges) {
  const auto& t = w.m.triangles;
  std::vector<std::vector<int64_t>> members(count);
  for (size_t i = 0; i < t.size(); ++i)
    if (part[i] >= 0) members[part[i]].push_back((int64_t)i);
  double total = 0.0;
  for (const auto& m : members) total += (double)m.size();
  std::vector<Part> parts(count);
  std::vector<int64_t> local(w.m.points.size(), -1);
  std::vector<char> on_constrained(w.m.points.size(), 0);
  for (const auto& [key, c] : w.constrained) {
    const auto [a, b] = Mesh::edge_ends(key);
    on_constrained[a] = on_constrained[b] = 1;
  }
  cut.assign(w.m.points.size(), 0);
  for (int p = 0; p < count; ++p) {
    Part& out = parts[p];
    for (int64_t u : members[p])
      for (int k = 0; k < 3; ++k)
        if (local[t[u][k]] < 0) local[t[u][k]] = (int64_t)out.global.size(), out.global.push_back(t[u][k]);
    for (int64_t g : out.global) out.in.mesh.points.push_back(w.m.points[g]), out.in.mesh.metric.push_back(w.m.metric[g]);
    for (int64_t u : members[p]) {
      out.weight += predicted(w.m, (size_t)u);
      out.in.mesh.triangles.push_back({local[t[u][0]], local[t[u][1]], local[t[u][2]]});
      if (!w.labels.empty()) out.in.geometry.labels.push_back(w.labels[u]);
      for (int k = 0; k < 3; ++k) {
        // only an edge between two mixed vertices can be a cut, only one between two
        // vertices of constrained edges constrained
        const int64_t a = t[u][ccw(k)], b = t[u][cw(k)];
        const bool maybe_cut = mixed[a] && mixed[b], maybe_constrained = on_constrained[a] && on_constrained[b];
        if (!maybe_cut && !maybe_constrained) continue;
        const int64_t o = nb[u][k];
        if (o >= 0 && part[o] != p) {  // a cut: frozen
          cut[a] = cut[b] = 1;
          if (a < b || part[o] < 0) cut_edges.push_back({a, b});
          continue;
        }
        if (!maybe_constrained || (o >= 0 && a > b)) continue;  // an inner edge is listed from its smaller end
        const uint64_t key = Mesh::edge_key(a, b);
        const auto it = w.constrained.find(key);
        if (it == w.constrained.end()) continue;
        out.in.geometry.edge_curves.push_back({local[a], local[b], it->second});
        out.owned.push_back(key);
      }
    }
    for (int64_t g : out.global) local[g] = -1;
    out.in.geometry.curves = curves;
    out.in.geometry.with_curves = true;
    out.in.geometry.complete = false;
    out.in.max_vertices =
        std::max((long long)out.global.size() + 3, (long long)std::ceil(max_vertices * members[p].size() / total));
  }
  return parts;
}

void run_part(Part& part, const RemeshOptions& opts, const std::function<bool()>& stop) {
  try {
    part.out = remesh_part(part.in, opts, stop);
    part.done = true;
  } catch (...) {
    part.error = std::current_exception();
  }
}

// Remeshes the parts on up to `threads` threads; this thread polls the caller's
// should_stop meanwhile (the workers see its answer through `stop`).
void run_parts(std::vector<Part>& parts, const RemeshOptions& opts, int threads,
               const std::function<bool()>& should_stop, std::atomic<bool>& stop) {
  std::atomic<size_t> next{0};
  std::mutex mu;
  std::condition_variable cv;
  int done = 0;
  const std::function<bool()> stopped = [&stop] { return stop.load(std::memory_order_relaxed); };
  const int n = std::max(1, std::min(threads, (int)parts.size()));
  std::vector<std::thread> pool;
  for (int i = 0; i < n; ++i)
    pool.emplace_back([&] {
      for (size_t k; (k = next++) < parts.size();) run_part(parts[k], opts, stopped);
      std::lock_guard<std::mutex> lock(mu);
      ++done;
      cv.notify_all();
    });
  {
    std::unique_lock<std::mutex> lock(mu);
    while (done < n) {
      cv.wait_for(lock, std::chrono::milliseconds(20));
      if (should_stop && !stop && done < n) {
        lock.unlock();
        if (should_stop()) stop = true;
        lock.lock();
      }
    }
  }
  for (auto& th : pool) th.join();
  for (auto& p : parts)
    if (p.error) std::rethrow_exception(p.error);
}

// `w` with each part's triangles replaced by its result. The vertices of the triangles
// left as they were and the cut vertices keep their order and come first (keep_id: their
// new ids, -1 for the others), then each part's other vertices in order.
Work merge(Work& w, const std::vector<int>& part, std::vector<Part>& parts, const std::vector<char>& cut,
           int threads, std::vector<int64_t>& keep_id) {
  const size_t n = w.m.points.size();
  std::vector<char> keep(cut.begin(), cut.end());
  for (size_t i = 0; i < w.m.triangles.size(); ++i)
    if (part[i] < 0)
      for (int k = 0; k < 3; ++k) keep[w.m.triangles[i][k]] = 1;
  keep_id.assign(n, -1);
  int64_t total = 0;
  for (size_t v = 0; v < n; ++v)
    if (keep[v]) keep_id[v] = total++;
  const int64_t kept = total;
  std::vector<std::vector<int64_t>> map(parts.size());
  for (size_t p = 0; p < parts.size(); ++p) {
    Part& pt = parts[p];
    map[p].assign(pt.out.mesh.points.size(), -1);
    for (size_t i = 0; i < pt.global.size(); ++i) {
      const int64_t g = pt.global[i];
      if (pt.out.index[i] < 0 || !keep[g]) continue;
      const Vec2 q = pt.out.mesh.points[pt.out.index[i]];
      if (q.x != w.m.points[g].x || q.y != w.m.points[g].y)
        throw MeshTopologyError("internal: a frozen vertex of a part moved");
      map[p][pt.out.index[i]] = keep_id[g];
    }
    for (auto& id : map[p])
      if (id < 0) id = total++;
  }
  for (size_t p = 0; p < parts.size(); ++p)
    for (size_t i = 0; i < parts[p].global.size(); ++i)
      if (cut[parts[p].global[i]] && parts[p].out.index[i] < 0)
        throw MeshTopologyError("internal: a frozen vertex of a part was removed");
  // w becomes the result in place: keep_id never exceeds a vertex's id, nor a kept
  // triangle's new place its old one, so the forward copies below read before they write
  Work r;
  r.m = std::move(w.m);
  r.labels = std::move(w.labels);
  const bool labelled = !r.labels.empty();
  for (size_t v = 0; v < n; ++v)
    if (keep[v]) r.m.points[keep_id[v]] = r.m.points[v], r.m.metric[keep_id[v]] = r.m.metric[v];
  r.m.points.resize(total);
  r.m.metric.resize(total);
  size_t left = 0;
  for (size_t i = 0; i < r.m.triangles.size(); ++i) {
    if (part[i] >= 0) continue;
    const Tri& x = r.m.triangles[i];
    r.m.triangles[left] = {keep_id[x[0]], keep_id[x[1]], keep_id[x[2]]};
    if (labelled) r.labels[left] = r.labels[i];
    ++left;
  }
  r.m.triangles.resize(left);
  if (labelled) r.labels.resize(left);
  for (const Part& pt : parts)
    for (uint64_t key : pt.owned) w.constrained.erase(key);
  for (const auto& [key, c] : w.constrained) {
    const auto [lo, hi] = Mesh::edge_ends(key);
    const int64_t a = keep_id[lo], b = keep_id[hi];
    if (a < 0 || b < 0) throw MeshTopologyError("internal: a constrained edge of no part was lost");
    r.constrained[Mesh::edge_key(a, b)] = c;
  }
  w = Work{};
  for (size_t p = 0; p < parts.size(); ++p)
    for (const auto& e : parts[p].out.geometry.edge_curves) r.constrained[Mesh::edge_key(map[p][e[0]], map[p][e[1]])] = e[2];
  // each part's vertices and triangles copied by one thread into its own ranges (a
  // frozen vertex, kept above, is not written again); each part freed once copied
  std::vector<size_t> first(parts.size() + 1, r.m.triangles.size());
  for (size_t p = 0; p < parts.size(); ++p) first[p + 1] = first[p] + parts[p].out.mesh.triangles.size();
  r.m.triangles.resize(first.back());
  if (labelled) r.labels.resize(first.back());
  const int workers = std::max(1, std::min(threads, (int)parts.size()));
  on_threads(workers, [&](int k) {
    for (size_t p = k; p < parts.size(); p += workers) {
      Part& pt = parts[p];
      const auto& mp = map[p];
      for (size_t j = 0; j < mp.size(); ++j)
        if (mp[j] >= kept) r.m.points[mp[j]] = pt.out.mesh.points[j], r.m.metric[mp[j]] = pt.out.mesh.metric[j];
      Tri* out = r.m.triangles.data() + first[p];
      for (const Tri& x : pt.out.mesh.triangles) *out++ = {mp[x[0]], mp[x[1]], mp[x[2]]};
      if (labelled) std::copy(pt.out.geometry.labels.begin(), pt.out.geometry.labels.end(), r.labels.begin() + first[p]);
      pt = Part{};
    }
  });
  return r;
}

// The zone within kZoneRings vertex rings of `seeds`: part 0, the rest -1.
std::vector<int> zone(const std::vector<Tri>& t, const Incidence& s, const std::vector<int64_t>& seeds) {
  std::vector<char> reached((s.start.size() - 1), 0);
  std::vector<int> part(t.size(), -1);
  std::vector<int64_t> front = seeds, next;
  for (int64_t v : front) reached[v] = 1;
  for (int ring = 0; ring < kZoneRings; ++ring) {
    next.clear();
    for (int64_t v : front)
      for (int64_t j = s.start[v]; j < s.start[v + 1]; ++j) {
        const int64_t u = s.tri[j];
        if (part[u] == 0) continue;
        part[u] = 0;
        for (int k = 0; k < 3; ++k)
          if (!reached[t[u][k]]) reached[t[u][k]] = 1, next.push_back(t[u][k]);
      }
    front.swap(next);
  }
  return part;
}

// Each part split into its connected pieces, numbered 0..count-1 in the order of their
// first triangle; returns the count. (Through vertices: once no part is pinched, two
// triangles of a part that share a vertex are joined through edges around it.)
int split_components(const std::vector<Tri>& t, const Incidence& s, std::vector<int>& part) {
  std::vector<int> piece(part.size(), -1);
  std::vector<int64_t> stack;
  int count = 0;
  for (size_t i = 0; i < part.size(); ++i) {
    if (part[i] < 0 || piece[i] >= 0) continue;
    piece[i] = count;
    stack.assign(1, (int64_t)i);
    while (!stack.empty()) {
      const int64_t u = stack.back();
      stack.pop_back();
      for (int64_t v : t[u])
        for (int64_t j = s.start[v]; j < s.start[v + 1]; ++j) {
          const int64_t o = s.tri[j];
          if (part[o] == part[u] && piece[o] < 0) piece[o] = count, stack.push_back(o);
        }
    }
    ++count;
  }
  part.swap(piece);
  return count;
}

void add_stats(RemeshStats& total, const RemeshStats& s, bool first_pass) {
  total.splits += s.splits, total.collapses += s.collapses, total.swaps += s.swaps, total.smooths += s.smooths;
  total.size_splits += s.size_splits;
  total.converged = total.converged && s.converged;
  total.stalled |= s.stalled;
  total.capped |= s.capped;
  total.interrupted |= s.interrupted;
  total.seconds_split += s.seconds_split, total.seconds_collapse += s.seconds_collapse;
  total.seconds_swap += s.seconds_swap, total.seconds_smooth += s.seconds_smooth;
  total.seconds_size_split += s.seconds_size_split, total.seconds_reorder += s.seconds_reorder;
  total.vertex_slots += s.vertex_slots, total.face_slots += s.face_slots, total.side_bytes += s.side_bytes;
  total.vertex_bytes = s.vertex_bytes, total.face_bytes = s.face_bytes;
  if (!first_pass) return;
  total.iterations = std::max(total.iterations, s.iterations);
  if (total.history.size() < s.history.size()) total.history.resize(s.history.size(), {0, 0, 0, 0});
  for (size_t i = 0; i < s.history.size(); ++i)
    for (int k = 0; k < 4; ++k) total.history[i][k] += s.history[i][k];
}

// The histograms of remesh's stats, on arrays: every triangle, and every edge once,
// measured from its smaller vertex; triangle ranges on `threads` threads. An inner edge is
// counted by the triangle that has it as (a, b) counter-clockwise with a < b, a boundary
// edge by its only triangle. Boundary edges join two vertices whose stars do not close:
// around a vertex of a manifold mesh the next and previous vertices of its triangles are
// the same set, so their difference of sums is zero, except at a boundary vertex, where
// it is the difference of its two boundary neighbours. Among the directed edges between
// such vertices (few), a boundary edge is one whose reverse is missing.
void fill_histograms(const Work& w, const RemeshOptions& opts, int threads, RemeshStats& stats) {
  const MeshArrays& m = w.m;
  const size_t nt = m.triangles.size();
  std::vector<int64_t> turn(m.points.size(), 0);
  for (const Tri& x : m.triangles)
    for (int j = 0; j < 3; ++j) turn[x[j]] += x[ccw(j)] - x[cw(j)];
  std::vector<std::array<int64_t, 2>> rim;  // directed edges between boundary vertices
  for (const Tri& x : m.triangles)
    for (int j = 0; j < 3; ++j)
      if (turn[x[j]] != 0 && turn[x[ccw(j)]] != 0) rim.push_back({x[j], x[ccw(j)]});
  std::sort(rim.begin(), rim.end());
  auto boundary = [&](int64_t a, int64_t b) {  // (a, b) is an edge of a triangle
    return turn[a] != 0 && turn[b] != 0 && !std::binary_search(rim.begin(), rim.end(), std::array<int64_t, 2>{b, a});
  };
  const int n = std::max(1, threads);
  std::vector<Histograms> part(n);
  on_threads(n, [&](int k) {
    Histograms& h = part[k];
    for (size_t i = nt * k / n; i < nt * (k + 1) / n; ++i) {
      const Tri& x = m.triangles[i];
      for (int j = 0; j < 3; ++j) {
        const int64_t a = x[j], b = x[ccw(j)];
        if (a < b) h.add_length(edge_length(opts.edge_length, m.metric[a], m.metric[b], m.points[b] - m.points[a]), opts);
        else if (boundary(a, b))
          h.add_length(edge_length(opts.edge_length, m.metric[b], m.metric[a], m.points[a] - m.points[b]), opts);
      }
      h.add_quality(quality(m.points[x[0]], m.points[x[1]], m.points[x[2]],
                            maxdet(m.metric[x[0]], m.metric[x[1]], m.metric[x[2]])));
    }
  });
  for (int k = 1; k < n; ++k) part[0].add(part[k]);
  part[0].write(stats);
}

// The points where the splits (split_parameter) cut the edge from (pa, ma) to (pb, mb)
// until no piece is longer than max_length_desired, from pa to pb, with their metrics.
struct NewPoint {
  Vec2 p;
  Metric2 m;
};
void bisect(Vec2 pa, const Metric2& ma, Vec2 pb, const Metric2& mb, const RemeshOptions& opts,
            std::vector<NewPoint>& out, int depth) {
  const Vec2 e = pb - pa;
  if (depth > 40 || !(edge_length(opts.edge_length, ma, mb, e) > opts.max_length_desired)) return;
  const double t = split_parameter(opts.edge_length, length(ma, e), length(mb, e));
  const Metric2 ends[2] = {ma, mb};
  const double wts[2] = {1.0 - t, t};
  const NewPoint mid{pa + t * e, interpolate_metric(opts.metric_interpolation, ends, wts, 2)};
  bisect(pa, ma, mid.p, mid.m, opts, out, depth + 1);
  out.push_back(mid);
  bisect(mid.p, mid.m, pb, mb, opts, out, depth + 1);
}

enum class Refined { none, some, too_many };

// The long cuts split (bisect; the new vertices of a constrained one projected onto its
// curve) and each triangle on one replaced by the fan from its centroid to its sides'
// vertices: the parts' frozen edges then have about unit length, and no part builds
// slivers against a long one. A cut whose fans would not all turn counter-clockwise
// (a curve bulging past a centroid) is left as it is. part (and w.labels, w.constrained)
// follow: each new triangle takes its old triangle's. More than max_pieces new vertices:
// too_many, and w is left as it was.
Refined refine_cuts(Work& w, std::vector<int>& part, const Adjacency& nb, const std::vector<char>& mixed,
                    const std::vector<Curve>& curves, const RemeshOptions& opts, double max_pieces) {
  std::vector<std::pair<uint64_t, std::vector<NewPoint>>> found;  // in the order met
  size_t pieces = 0;
  const size_t nt = w.m.triangles.size();
  std::vector<size_t> touched;  // triangles on a split cut
  for (size_t i = 0; i < nt; ++i)
    for (int k = 0; k < 3 && part[i] >= 0; ++k) {
      const int64_t a = w.m.triangles[i][ccw(k)], b = w.m.triangles[i][cw(k)];
      if (a > b || !mixed[a] || !mixed[b]) continue;
      const int64_t o = nb[i][k];
      if (o < 0 || part[o] == part[i]) continue;
      std::vector<NewPoint> pts;
      bisect(w.m.points[a], w.m.metric[a], w.m.points[b], w.m.metric[b], opts, pts, 0);
      if (pts.empty()) continue;
      pieces += pts.size();
      if ((double)pieces > max_pieces) return Refined::too_many;
      const auto c = w.constrained.find(Mesh::edge_key(a, b));
      if (c != w.constrained.end())
        for (NewPoint& q : pts) {
          const Curve& curve = curves[c->second];
          q.p = curve.kind() == Curve::line ? curve.line_projection(q.p) : curve.evaluate(curve.project(q.p));
        }
      found.push_back({Mesh::edge_key(a, b), std::move(pts)});
      touched.push_back(i), touched.push_back((size_t)o);
    }
  if (found.empty()) return Refined::none;
  std::unordered_map<uint64_t, std::vector<int64_t>> inside;  // cut -> its new vertices, from its smaller end
  for (auto& [key, pts] : found) {
    std::vector<int64_t>& ids = inside[key];
    for (const NewPoint& q : pts) {
      ids.push_back((int64_t)w.m.points.size());
      w.m.points.push_back(q.p);
      w.m.metric.push_back(q.m);
    }
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  // A triangle's ring: its vertices with the new ones of its split sides, counter-clockwise.
  std::vector<int64_t> ring;
  auto ring_of = [&](const Tri& x) {
    ring.clear();
    for (int j = 0; j < 3; ++j) {
      ring.push_back(x[j]);
      const auto it = inside.find(Mesh::edge_key(x[j], x[ccw(j)]));
      if (it == inside.end()) continue;
      if (x[j] < x[ccw(j)]) ring.insert(ring.end(), it->second.begin(), it->second.end());
      else ring.insert(ring.end(), it->second.rbegin(), it->second.rend());
    }
  };
  auto centroid = [&](const Tri& x) { return (1.0 / 3.0) * (w.m.points[x[0]] + w.m.points[x[1]] + w.m.points[x[2]]); };
  for (bool rejected = true; rejected;) {
    rejected = false;
    for (size_t i : touched) {
      const Tri& x = w.m.triangles[i];
      ring_of(x);
      const Vec2 g = centroid(x);
      bool fine = true;
      for (size_t k = 0; k < ring.size() && fine; ++k)
        fine = positive(g, w.m.points[ring[k]], w.m.points[ring[(k + 1) % ring.size()]]);
      if (fine) continue;
      for (int j = 0; j < 3; ++j) rejected |= inside.erase(Mesh::edge_key(x[j], x[ccw(j)])) > 0;
    }
  }
  if (inside.empty()) return Refined::none;  // (the new points stay unused: no part takes them)
  for (const auto& [key, pts] : inside) {  // a split constrained edge: its pieces on its curve
    const auto c = w.constrained.find(key);
    if (c == w.constrained.end()) continue;
    const int64_t curve = c->second;
    w.constrained.erase(c);
    auto [prev, last] = Mesh::edge_ends(key);
    for (size_t k = 0; k <= pts.size(); ++k) {
      const int64_t next = k < pts.size() ? pts[k] : last;
      w.constrained[Mesh::edge_key(prev, next)] = curve;
      prev = next;
    }
  }
  std::vector<Tri> tris;
  std::vector<int64_t> labels;
  std::vector<int> parts;
  const bool labelled = !w.labels.empty();
  for (size_t i = 0; i < nt; ++i) {
    const Tri x = w.m.triangles[i];
    ring_of(x);
    auto add = [&](const Tri& y) {
      tris.push_back(y);
      parts.push_back(part[i]);
      if (labelled) labels.push_back(w.labels[i]);
    };
    if (ring.size() == 3) {
      add(x);
      continue;
    }
    const int64_t g = (int64_t)w.m.points.size();
    const Metric2 ends[3] = {w.m.metric[x[0]], w.m.metric[x[1]], w.m.metric[x[2]]};
    const double third[3] = {1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0};
    w.m.points.push_back(centroid(x));
    w.m.metric.push_back(interpolate_metric(opts.metric_interpolation, ends, third, 3));
    for (size_t k = 0; k < ring.size(); ++k) add({g, ring[k], ring[(k + 1) % ring.size()]});
  }
  w.m.triangles.swap(tris);
  w.labels.swap(labels);
  part.swap(parts);
  return Refined::some;
}

std::array<double, 4> segment(const MeshArrays& m, const std::array<int64_t, 2>& e) {
  return {m.points[e[0]].x, m.points[e[0]].y, m.points[e[1]].x, m.points[e[1]].y};
}

enum class Step { done, no_partition, long_cuts };

// A result that came from elsewhere (another process) fits its part: one index per input
// vertex, every vertex number in range.
void check_result(const Part& part, const PartResult& r, const std::vector<Curve>& curves, bool labelled) {
  const int64_t n = (int64_t)r.mesh.points.size();
  auto fail = [](const std::string& what) { throw std::invalid_argument("part result: " + what); };
  if (r.mesh.metric.size() != r.mesh.points.size()) fail("metric and points differ in length");
  if (r.index.size() != part.global.size())
    fail("index has " + std::to_string(r.index.size()) + " entries for the part's " +
         std::to_string(part.global.size()) + " input vertices");
  for (int64_t i : r.index)
    if (i < -1 || i >= n) fail("index entry " + std::to_string(i) + " out of range");
  for (const Tri& x : r.mesh.triangles)
    for (int64_t v : x)
      if (v < 0 || v >= n) fail("triangle vertex " + std::to_string(v) + " out of range");
  if (labelled && r.geometry.labels.size() != r.mesh.triangles.size()) fail("one label per triangle expected");
  for (const auto& e : r.geometry.edge_curves)
    if (e[0] < 0 || e[0] >= n || e[1] < 0 || e[1] >= n || e[2] < 0 || e[2] >= (int64_t)curves.size())
      fail("edge_curves row out of range");
}

}  // namespace

PartResult remesh_part(PartInput& in, const RemeshOptions& opts, const std::function<bool()>& should_stop) {
  check_remesh_options(opts);
  PartResult r;
  const size_t n_in = in.mesh.points.size();
  std::unique_ptr<Mesh> mesh;
  try {
    mesh = std::make_unique<Mesh>(in.mesh, should_stop, &in.geometry);
  } catch (const ConstructionInterrupted&) {  // stopped before it began: unchanged
    r.geometry = unchanged_geometry(in.geometry, in.mesh.triangles.size());
    r.mesh = std::move(in.mesh);
    r.index.resize(n_in);
    std::iota(r.index.begin(), r.index.end(), 0);
    r.stats.interrupted = true;
    return r;
  }
  in.mesh = MeshArrays{};  // no longer needed
  RemeshOptions o = opts;
  if (in.max_vertices > 0) o.max_vertices = in.max_vertices;
  run_loop(*mesh, o, r.stats);
  std::vector<int64_t> numbering;
  r.mesh = mesh->to_arrays(&r.geometry, o.reorder, &numbering);
  r.index.assign(n_in, -1);
  for (size_t id = 0; id < numbering.size(); ++id)
    if (const int64_t i = mesh->input_index(id); i >= 0 && numbering[id] >= 0) r.index[i] = numbering[id];
  return r;
}

struct PartitionedRemesh::State {
  RemeshOptions opts;
  bool built = false;
  Work w;
  std::vector<Curve> curves;
  std::vector<double> weights;  // predicted output of each input triangle
  double asked = 0.0;
  RemeshStats stats;
  // the last cut: its parts, the part of each triangle (-1: not cut out), its cut vertices
  std::vector<Part> parts;
  std::vector<int> part;
  std::vector<char> cut;
  bool first_pass = true, zone_done = false;
  Clock::time_point cut_at;
  std::vector<int64_t> cut_vertices;  // the first cut's, numbered in the merged mesh
  std::atomic<bool> stop{false};

  // Cuts `part` out of w; w is untouched unless done (no manifold partition; cuts asking
  // for more than max_pieces new vertices). Once the parts are cut out, the balls and
  // adjacency of w are freed (the merge then holds two meshes at once).
  Step cut_step(std::vector<int> p, std::unique_ptr<Adjacency>& nb_own, std::unique_ptr<Incidence>& balls_in,
                double max_pieces, std::vector<std::array<double, 4>>& cut_segments) {
    const Incidence& s = *balls_in;
    const Adjacency& nb_in = *nb_own;
    if (!fix_pinches(w.m.triangles, s, nb_in, p)) return Step::no_partition;
    // (nb_in is not used once refine_cuts has changed the triangles it reads)
    std::unique_ptr<Incidence> refined_stars;
    std::unique_ptr<Adjacency> refined;
    const Refined r = refine_cuts(w, p, nb_in, mixed_vertices(s, p), curves, opts, max_pieces);
    if (r == Refined::too_many) return Step::long_cuts;
    if (r == Refined::some) {
      refined_stars = std::make_unique<Incidence>(w.m.points.size(), w.m.triangles);
      refined = std::make_unique<Adjacency>(w.m.triangles, *refined_stars);
    }
    const Adjacency& nb = refined ? *refined : nb_in;
    const Incidence& balls = refined ? *refined_stars : s;
    const int count = split_components(w.m.triangles, balls, p);
    std::vector<std::array<int64_t, 2>> cut_edges;
    long long outside = 0;
    for (int x : p) outside += x < 0;
    const long long cap = first_pass ? opts.max_vertices : std::max(3LL, opts.max_vertices - outside / 2);
    parts = build_parts(w, nb, mixed_vertices(balls, p), p, count, curves, cap, cut, cut_edges);
    refined.reset(), refined_stars.reset(), nb_own.reset(), balls_in.reset();
    for (const auto& e : cut_edges) cut_segments.push_back(segment(w.m, e));
    if (!first_pass)
      for (const Part& x : parts) stats.zone_triangles += (long long)x.in.mesh.triangles.size();
    part.swap(p);
    cut_at = Clock::now();
    return Step::done;
  }
};

PartitionedRemesh::PartitionedRemesh(const MeshArrays& in, const RemeshOptions& opts, const Geometry* geometry,
                                     const std::function<bool()>& should_stop)
    : s_(std::make_unique<State>()) {
  check_remesh_options(opts);
  State& s = *s_;
  s.opts = opts;
  std::unique_ptr<Mesh> whole;
  try {
    whole = std::make_unique<Mesh>(in, should_stop, geometry);
  } catch (const ConstructionInterrupted&) {
    return;  // built() is false
  }
  s.built = true;
  GeometryOut g;
  s.w.m = whole->to_arrays(&g);
  s.curves = whole->curves;
  if (whole->labelled) s.w.labels = std::move(g.labels);
  for (const auto& e : g.edge_curves) s.w.constrained[Mesh::edge_key(e[0], e[1])] = e[2];
  whole.reset();
  s.weights.resize(s.w.m.triangles.size());
  for (size_t i = 0; i < s.weights.size(); ++i) s.asked += s.weights[i] = predicted(s.w.m, i);
  s.stats.converged = true;
}

PartitionedRemesh::~PartitionedRemesh() = default;

bool PartitionedRemesh::built() const { return s_->built; }

bool PartitionedRemesh::cut(int parts) {
  State& s = *s_;
  if (!s.built || !s.first_pass || !s.parts.empty()) throw std::logic_error("PartitionedRemesh::cut: not the first step");
  const auto t0 = Clock::now();
  // Fewer parts while the cuts through the input would ask for more frozen vertices than
  // kCutPieces sqrt(parts * asked), a compact partition's few: an input far coarser than
  // its metric across an anisotropic layer, whose parts would spend more on their frozen
  // cuts than they save (then the serial loop).
  auto balls = std::make_unique<Incidence>(s.w.m.points.size(), s.w.m.triangles);
  auto nb = std::make_unique<Adjacency>(s.w.m.triangles, *balls);
  Step step = Step::long_cuts;
  for (int n = parts; n > 1 && step != Step::done; n /= 2) {
    s.stats.parts = n;
    step = s.cut_step(hilbert_parts(s.w.m, s.weights, s.asked, n), nb, balls, kCutPieces * std::sqrt(n * s.asked),
                      s.stats.cut_edges);
  }
  s.stats.seconds_partition += since(t0);
  if (step != Step::done) s.stats.parts = 1;
  return step == Step::done;
}

bool PartitionedRemesh::cut_zone() {
  State& s = *s_;
  if (s.first_pass || !s.parts.empty()) throw std::logic_error("PartitionedRemesh::cut_zone: not after the first merge");
  if (s.stop || s.stats.interrupted || s.cut_vertices.empty() || s.zone_done) return false;
  s.zone_done = true;
  const auto t0 = Clock::now();
  auto balls = std::make_unique<Incidence>(s.w.m.points.size(), s.w.m.triangles);
  auto nb = std::make_unique<Adjacency>(s.w.m.triangles, *balls);
  std::vector<int> part = zone(s.w.m.triangles, *balls, s.cut_vertices);
  const Step step = s.cut_step(std::move(part), nb, balls, HUGE_VAL, s.stats.zone_edges);
  s.stats.seconds_merge += since(t0);
  if (step != Step::done) s.stats.converged = false;  // the zone could not be cut out: the cuts stay
  return step == Step::done;
}

size_t PartitionedRemesh::pending() const { return s_->parts.size(); }
const PartInput& PartitionedRemesh::input(size_t k) const { return s_->parts.at(k).in; }
double PartitionedRemesh::weight(size_t k) const { return s_->parts.at(k).weight; }
void PartitionedRemesh::release_input(size_t k) { s_->parts.at(k).in.mesh = MeshArrays{}; }
const std::vector<Curve>& PartitionedRemesh::curves() const { return s_->curves; }

void PartitionedRemesh::set_result(size_t k, PartResult result) {
  State& s = *s_;
  Part& p = s.parts.at(k);
  check_result(p, result, s.curves, !s.w.labels.empty());
  p.out = std::move(result);
  p.done = true;
}

void PartitionedRemesh::run_pending(int threads, const std::function<bool()>& should_stop) {
  State& s = *s_;
  run_parts(s.parts, s.opts, threads, should_stop, s.stop);
#ifdef __GLIBC__
  // the parts' meshes were freed in the workers' malloc arenas, which glibc keeps: given
  // back, so that the merge's arrays do not come on top of them (peak memory)
  malloc_trim(0);
#endif
}

void PartitionedRemesh::merge() {
  State& s = *s_;
  if (s.parts.empty()) throw std::logic_error("PartitionedRemesh::merge: nothing was cut");
  for (size_t k = 0; k < s.parts.size(); ++k)
    if (!s.parts[k].done) throw std::invalid_argument("part " + std::to_string(k) + " has no result");
  (s.first_pass ? s.stats.seconds_parts : s.stats.seconds_zone) += since(s.cut_at);
  const auto t0 = Clock::now();
  for (const Part& p : s.parts) add_stats(s.stats, p.out.stats, s.first_pass);
  std::vector<int64_t> keep_id;
  s.w = anisoadapt::merge(s.w, s.part, s.parts, s.cut, resolve_threads(s.opts), keep_id);
  if (s.first_pass)
    for (size_t v = 0; v < s.cut.size(); ++v)
      if (s.cut[v]) s.cut_vertices.push_back(keep_id[v]);
  s.parts.clear(), s.part.clear(), s.cut.clear();
  s.first_pass = false;
  s.stats.seconds_merge += since(t0);
}

void PartitionedRemesh::finish(int threads, const OutputAllocator& allocate, GeometryOut* geometry_out) {
  State& s = *s_;
  if (!s.parts.empty()) throw std::logic_error("PartitionedRemesh::finish: parts pending");
  const auto t0 = Clock::now();
  RemeshStats& stats = s.stats;
  stats.interrupted |= (bool)s.stop;
  stats.converged = stats.converged && !stats.interrupted && !stats.capped;
  const Work& w = s.w;
  fill_histograms(w, s.opts, threads, stats);
  const OutputBuffers out = allocate(w.m.points.size(), w.m.triangles.size());
  // in ranges on the threads (the first touch of fresh output pages costs about what the
  // copy does)
  const int n = std::max(1, threads);
  const size_t nv = w.m.points.size(), nt = w.m.triangles.size();
  on_threads(n, [&](int k) {
    for (size_t i = nv * k / n; i < nv * (k + 1) / n; ++i) {
      out.points[2 * i] = w.m.points[i].x, out.points[2 * i + 1] = w.m.points[i].y;
      const Metric2& m = w.m.metric[i];
      out.metric[3 * i] = m.xx, out.metric[3 * i + 1] = m.xy, out.metric[3 * i + 2] = m.yy;
    }
    const size_t a = nt * k / n, b = nt * (k + 1) / n;
    if (b > a) std::memcpy(out.triangles + 3 * a, w.m.triangles.data() + a, (b - a) * sizeof(Tri));
  });
  if (geometry_out) {
    geometry_out->labels = w.labels.empty() ? std::vector<int64_t>(w.m.triangles.size(), 0) : w.labels;
    geometry_out->edge_curves.clear();
    for (const auto& [key, c] : w.constrained) {
      const auto [a, b] = Mesh::edge_ends(key);
      geometry_out->edge_curves.push_back({a, b, c});
    }
    std::sort(geometry_out->edge_curves.begin(), geometry_out->edge_curves.end());
  }
  stats.seconds_merge += since(t0);
}

const RemeshStats& PartitionedRemesh::stats() const { return s_->stats; }

int remesh_parts_count(const MeshArrays& in, const RemeshOptions& opts) {
  if (opts.parts > 0) return opts.parts;
  const int threads = resolve_threads(opts);
  if (threads <= 1 || in.metric.size() != in.points.size()) return 1;
  const int64_t n = (int64_t)in.points.size();
  double total = 0.0;
  for (size_t i = 0; i < in.triangles.size(); ++i) {
    for (int64_t v : in.triangles[i])
      if (v < 0 || v >= n) return 1;  // the serial path says what is wrong
    total += predicted(in, i);
  }
  if (!(total >= 2.0 * kMinPartTriangles)) return 1;  // also NaN
  // A touch-up (few edges outside the length band: the loop's work is in proportion to
  // them) stays serial: the partitioned driver's own serial work (the whole mesh built
  // for its checks, the merge) costs about a serial touch-up, more than the threads save.
  long long edges = 0, outside = 0;
  for (const Tri& x : in.triangles)
    for (int k = 0; k < 3; ++k) {
      const int64_t a = x[k], b = x[ccw(k)];
      const double l = edge_length(opts.edge_length, in.metric[a], in.metric[b], in.points[b] - in.points[a]);
      ++edges;
      outside += !(l >= opts.min_length_desired && l <= opts.max_length_desired);
    }
  if ((double)outside < kMinChangeFraction * (double)edges) return 1;
  return (int)std::min<double>(threads, std::floor(total / kMinPartTriangles));
}

void remesh_parallel(const MeshArrays& in, const RemeshOptions& opts, int parts, RemeshStats& stats,
                     const std::function<bool()>& should_stop, const OutputAllocator& allocate,
                     const Geometry* geometry, GeometryOut* geometry_out) {
  const int threads = resolve_threads(opts);
  PartitionedRemesh run(in, opts, geometry, should_stop);
  if (!run.built()) {  // stopped while reading the input
    return_input(in, stats, allocate, geometry, geometry_out);
    return;
  }
  if (!run.cut(parts)) {  // no manifold partition, or cuts too long: the serial loop
    RemeshOptions serial = opts;
    serial.parts = 1;
    remesh_into(in, serial, stats, should_stop, allocate, geometry, geometry_out);
    return;
  }
  run.run_pending(threads, should_stop);
  run.merge();
  if (run.cut_zone()) {
    run.run_pending(threads, should_stop);
    run.merge();
  }
  run.finish(threads, allocate, geometry && geometry_out ? geometry_out : nullptr);
  stats = run.stats();
}

}  // namespace anisoadapt
