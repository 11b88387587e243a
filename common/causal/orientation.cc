#include "common/causal/orientation.h"

#include <cstdio>
#include <cstdlib>
#include <deque>

namespace avdrl::causal {
namespace {

// Sets both marks of u-v to tails when the edge exists (the reference's two-node
// reset_orientations(Tail, {u, v})).
void MakeUndirected(int u, int v, Pag* pag) {
  if (u == v || !pag->Adjacent(u, v)) return;
  pag->SetMark(u, v, Mark::kTail);
  pag->SetMark(v, u, Mark::kTail);
}

// Nodes x != excluded ones with IsPossibleParent(parent, x), ascending.
std::vector<int> PossibleChildren(const Pag& pag, int parent, std::initializer_list<int> excluded) {
  std::vector<int> out;
  for (int x = 0; x < pag.num_nodes(); ++x) {
    bool skip = false;
    for (int e : excluded) skip = skip || x == e;
    if (!skip && pag.IsPossibleParent(parent, x)) out.push_back(x);
  }
  return out;
}

std::vector<int> PossibleParents(const Pag& pag, int child, std::initializer_list<int> excluded) {
  std::vector<int> out;
  for (int x = 0; x < pag.num_nodes(); ++x) {
    bool skip = false;
    for (int e : excluded) skip = skip || x == e;
    if (!skip && pag.IsPossibleParent(x, child)) out.push_back(x);
  }
  return out;
}

// The recursive search behind FindUncoveredPath. `pool` marks the nodes the path may still use; each
// level removes its own four nodes from a copy, as the reference does (no visited set is shared
// between sibling branches).
std::optional<std::vector<int>> UncoveredPathIn(const Pag& pag, int x, int y, int nx, int ny,
                                                std::vector<char> pool,
                                                const EdgeCondition& condition) {
  if (nx == ny) return std::vector<int>{nx};
  pool[x] = pool[y] = pool[nx] = pool[ny] = 0;
  if (condition(nx, ny) && !pag.Adjacent(nx, y) && !pag.Adjacent(x, ny)) {
    return std::vector<int>{nx, ny};
  }
  std::vector<int> extensions;
  for (int c : pag.Neighbors(nx)) {
    if (pool[c] && condition(nx, c) && !pag.Adjacent(x, c)) extensions.push_back(c);
  }
  for (int c : extensions) {
    std::optional<std::vector<int>> rest = UncoveredPathIn(pag, nx, y, c, ny, pool, condition);
    if (rest.has_value()) {
      std::vector<int> path{nx};
      path.insert(path.end(), rest->begin(), rest->end());
      return path;
    }
  }
  return std::nullopt;
}

using RuleFn = bool (*)(const SeparationSets&, Pag*);

bool Rule1(const SeparationSets&, Pag* pag) { return OrientRule1(pag); }
bool Rule2(const SeparationSets&, Pag* pag) { return OrientRule2(pag); }
bool Rule3(const SeparationSets&, Pag* pag) { return OrientRule3(pag); }
bool Rule4(const SeparationSets& s, Pag* pag) { return OrientRule4(s, pag); }
bool Rule5(const SeparationSets&, Pag* pag) { return OrientRule5(pag); }
bool Rule6(const SeparationSets&, Pag* pag) { return OrientRule6(pag); }
bool Rule7(const SeparationSets&, Pag* pag) { return OrientRule7(pag); }
bool Rule8(const SeparationSets&, Pag* pag) { return OrientRule8(pag); }
bool Rule9(const SeparationSets&, Pag* pag) { return OrientRule9(pag); }
bool Rule10(const SeparationSets&, Pag* pag) { return OrientRule10(pag); }

constexpr RuleFn kRules[] = {Rule1, Rule2, Rule3, Rule4, Rule5, Rule6, Rule7, Rule8, Rule9, Rule10};
constexpr int kNumRules = 10;

}  // namespace

bool IsPossibleCollider(const Pag& pag, int x, int middle, int y) {
  if (x == y || !pag.Adjacent(x, middle) || !pag.Adjacent(middle, y)) return false;
  return pag.Adjacent(x, y) ||
         (pag.MarkAt(x, middle) == Mark::kArrow && pag.MarkAt(y, middle) == Mark::kArrow);
}

std::vector<bool> PossibleAncestors(const Pag& pag, int target) {
  const int n = pag.num_nodes();
  std::vector<bool> ancestor(n, false);
  std::deque<int> queue{target};
  while (!queue.empty()) {
    const int w = queue.front();
    queue.pop_front();
    for (int u : pag.Neighbors(w)) {
      if (!ancestor[u] && u != target && pag.IsPossibleParent(u, w)) {
        ancestor[u] = true;
        queue.push_back(u);
      }
    }
  }
  return ancestor;
}

std::optional<std::vector<int>> FindUncoveredPath(const Pag& pag, int x, int y, int nx, int ny,
                                                  const EdgeCondition& condition) {
  if (nx == ny) return std::vector<int>{nx};
  const EdgeCondition adjacency = [&pag](int a, int b) { return pag.Adjacent(a, b); };
  std::vector<char> pool(pag.num_nodes(), 1);
  return UncoveredPathIn(pag, x, y, nx, ny, std::move(pool), condition ? condition : adjacency);
}

int FindDiscriminatingPathStart(const Pag& pag, int a, int b, int c) {
  const int n = pag.num_nodes();
  std::vector<char> visited(n, 0);
  visited[a] = visited[b] = visited[c] = 1;
  std::vector<int> frontier{a};
  while (!frontier.empty()) {
    std::vector<char> in_next(n, 0);
    for (int current : frontier) {
      for (int d : pag.NodesWithMarkAt(current, Mark::kArrow)) {
        if (d == a || d == b || d == c) continue;
        if (!pag.Adjacent(d, c)) return d;
        if (!visited[d] && pag.IsParent(d, c) && pag.MarkAt(current, d) == Mark::kArrow) {
          in_next[d] = 1;
        }
      }
    }
    frontier.clear();
    for (int v = 0; v < n; ++v) {
      if (in_next[v]) {
        visited[v] = 1;
        frontier.push_back(v);
      }
    }
  }
  return -1;
}

void OrientVStructures(const SeparationSets& sepsets, Pag* pag) {
  const int n = pag->num_nodes();
  for (int z = 0; z < n; ++z) {
    const std::vector<int> neighbors = pag->Neighbors(z);
    for (size_t i = 0; i < neighbors.size(); ++i) {
      for (size_t j = i + 1; j < neighbors.size(); ++j) {
        const int x = neighbors[i];
        const int y = neighbors[j];
        if (pag->Adjacent(x, y) || sepsets.Contains(x, y, z)) continue;
        pag->SetMark(x, z, Mark::kArrow);
        pag->SetMark(y, z, Mark::kArrow);
      }
    }
  }
}

// R1: a *-> b o-* c, a and c not adjacent => b --> c.
bool OrientRule1(Pag* pag) {
  bool modified = false;
  for (int b = 0; b < pag->num_nodes(); ++b) {
    const std::vector<int> a_nodes = pag->NodesWithMarkAt(b, Mark::kArrow);
    const std::vector<int> c_nodes = pag->NodesWithMarkAt(b, Mark::kCircle);
    for (int a : a_nodes) {
      for (int c : c_nodes) {
        if (pag->Adjacent(a, c)) continue;
        pag->SetMark(c, b, Mark::kTail);
        pag->SetMark(b, c, Mark::kArrow);
        modified = true;
      }
    }
  }
  return modified;
}

// R2: a *-o c and (a *-> b --> c or a --> b *-> c) => arrowhead at c on a-c.
bool OrientRule2(Pag* pag) {
  bool modified = false;
  const int n = pag->num_nodes();
  for (int b = 0; b < n; ++b) {
    const std::vector<int> a_nodes = pag->NodesWithMarkAt(b, Mark::kArrow);
    for (int c : pag->NodesWithMarkAt(b, Mark::kTail)) {
      if (pag->MarkAt(b, c) != Mark::kArrow) continue;
      for (int a : a_nodes) {
        if (pag->MarkAt(a, c) == Mark::kCircle) {
          pag->SetMark(a, c, Mark::kArrow);
          modified = true;
        }
      }
    }
  }
  for (int c = 0; c < n; ++c) {
    const std::vector<int> b_nodes = pag->NodesWithMarkAt(c, Mark::kArrow);
    for (int b : b_nodes) {
      for (int a : pag->NodesWithMarkAt(b, Mark::kArrow)) {
        if (pag->MarkAt(b, a) != Mark::kTail) continue;
        if (pag->MarkAt(a, c) == Mark::kCircle) {
          pag->SetMark(a, c, Mark::kArrow);
          modified = true;
        }
      }
    }
  }
  return modified;
}

// R3: a *-> b <-* c, a and c not adjacent, a *-o d o-* c, d *-o b => d *-> b.
bool OrientRule3(Pag* pag) {
  bool modified = false;
  const int n = pag->num_nodes();
  for (int b = 0; b < n; ++b) {
    const std::vector<int> d_nodes = pag->NodesWithMarkAt(b, Mark::kCircle);
    for (int d : d_nodes) {
      // Recomputed for every d: arrowheads put at b for earlier d's count here.
      std::vector<int> ac_nodes;
      for (int v = 0; v < n; ++v) {
        if (pag->MarkAt(v, b) == Mark::kArrow && pag->MarkAt(v, d) == Mark::kCircle) {
          ac_nodes.push_back(v);
        }
      }
      for (size_t i = 0; i < ac_nodes.size(); ++i) {
        for (size_t j = i + 1; j < ac_nodes.size(); ++j) {
          if (pag->Adjacent(ac_nodes[i], ac_nodes[j])) continue;
          pag->SetMark(d, b, Mark::kArrow);
          modified = true;
        }
      }
    }
  }
  return modified;
}

// R4: a discriminating path <d, ..., a, b, c> with b o-* c: b --> c when b is in sepset(d, c),
// otherwise a <-> b <-> c. The circle at b is not re-checked for further a's of the same (b, c), as
// in the reference.
bool OrientRule4(const SeparationSets& sepsets, Pag* pag) {
  bool modified = false;
  const int n = pag->num_nodes();
  for (int b = 0; b < n; ++b) {
    const std::vector<int> c_nodes = pag->NodesWithMarkAt(b, Mark::kCircle);
    for (int c : c_nodes) {
      std::vector<int> parents_of_c;
      for (int a = 0; a < n; ++a) {
        if (pag->IsParent(a, c)) parents_of_c.push_back(a);
      }
      for (int a : parents_of_c) {
        if (pag->MarkAt(b, a) != Mark::kArrow) continue;
        const int d = FindDiscriminatingPathStart(*pag, a, b, c);
        if (d < 0) continue;
        if (sepsets.Contains(d, c, b)) {
          pag->SetMark(b, c, Mark::kArrow);
          pag->SetMark(c, b, Mark::kTail);
        } else {
          pag->SetMark(b, a, Mark::kArrow);
          pag->SetMark(a, b, Mark::kArrow);
          pag->SetMark(b, c, Mark::kArrow);
          pag->SetMark(c, b, Mark::kArrow);
        }
        modified = true;
      }
    }
  }
  return modified;
}

// R5: a o-o b with an uncovered circle path <a, x, ..., y, b>, x not adjacent to b, y not adjacent
// to a => a --- b and every edge of the path ---.
bool OrientRule5(Pag* pag) {
  bool modified = false;
  const int n = pag->num_nodes();
  std::vector<std::pair<int, int>> circle_edges;
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      if (pag->IsEdge(a, b, Mark::kCircle, Mark::kCircle)) circle_edges.emplace_back(a, b);
    }
  }
  const EdgeCondition circle_circle = [pag](int u, int v) {
    return pag->IsEdge(u, v, Mark::kCircle, Mark::kCircle);
  };
  for (const auto& [a, b] : circle_edges) {
    std::vector<int> a_neighbors;
    std::vector<int> b_neighbors;
    for (int v = 0; v < n; ++v) {
      if (v == a || v == b) continue;
      if (pag->IsEdge(a, v, Mark::kCircle, Mark::kCircle) && !pag->Adjacent(b, v)) {
        a_neighbors.push_back(v);
      }
      if (pag->IsEdge(b, v, Mark::kCircle, Mark::kCircle) && !pag->Adjacent(a, v)) {
        b_neighbors.push_back(v);
      }
    }
    for (int x : a_neighbors) {
      for (int y : b_neighbors) {
        const std::optional<std::vector<int>> path = FindUncoveredPath(*pag, a, b, x, y, circle_circle);
        if (!path.has_value()) continue;
        modified = true;
        MakeUndirected(a, b, pag);
        std::vector<int> full{a};
        full.insert(full.end(), path->begin(), path->end());
        full.push_back(b);
        for (size_t i = 0; i + 1 < full.size(); ++i) MakeUndirected(full[i], full[i + 1], pag);
      }
    }
  }
  return modified;
}

// R6: a --- b o-* c => b --* c.
bool OrientRule6(Pag* pag) {
  bool modified = false;
  for (int b = 0; b < pag->num_nodes(); ++b) {
    bool has_undirected = false;
    for (int a : pag->NodesWithMarkAt(b, Mark::kTail)) {
      has_undirected = has_undirected || pag->MarkAt(b, a) == Mark::kTail;
    }
    if (!has_undirected) continue;
    for (int c : pag->NodesWithMarkAt(b, Mark::kCircle)) {
      pag->SetMark(c, b, Mark::kTail);
      modified = true;
    }
  }
  return modified;
}

// R7: a --o b o-* c, a and c not adjacent => b --* c.
bool OrientRule7(Pag* pag) {
  bool modified = false;
  for (int b = 0; b < pag->num_nodes(); ++b) {
    const std::vector<int> c_nodes = pag->NodesWithMarkAt(b, Mark::kCircle);
    std::vector<int> a_nodes;
    for (int a : c_nodes) {
      if (pag->MarkAt(b, a) == Mark::kTail) a_nodes.push_back(a);
    }
    for (int a : a_nodes) {
      for (int c : c_nodes) {
        if (a == c || pag->Adjacent(a, c)) continue;
        pag->SetMark(c, b, Mark::kTail);
        modified = true;
      }
    }
  }
  return modified;
}

// R8: (a --> b or a --o b), b --> c, a o-> c => a --> c.
bool OrientRule8(Pag* pag) {
  bool modified = false;
  const int n = pag->num_nodes();
  for (int b = 0; b < n; ++b) {
    std::vector<int> a_nodes;
    std::vector<int> c_nodes;
    for (int v = 0; v < n; ++v) {
      const Mark at_b = pag->MarkAt(v, b);
      if ((at_b == Mark::kArrow || at_b == Mark::kCircle) && pag->MarkAt(b, v) == Mark::kTail) {
        a_nodes.push_back(v);
      }
      if (at_b == Mark::kTail && pag->MarkAt(b, v) == Mark::kArrow) c_nodes.push_back(v);
    }
    for (int a : a_nodes) {
      for (int c : c_nodes) {
        if (pag->IsEdge(a, c, Mark::kCircle, Mark::kArrow)) {
          pag->SetMark(c, a, Mark::kTail);
          modified = true;
        }
      }
    }
  }
  return modified;
}

// R9: a o-> c with an uncovered possibly directed path <a, b, ..., d, c>, b and c not adjacent =>
// a --> c. Returns after the first orientation; the fixpoint loop calls it again.
bool OrientRule9(Pag* pag) {
  const int n = pag->num_nodes();
  const EdgeCondition possible_parent = [pag](int u, int v) { return pag->IsPossibleParent(u, v); };
  for (int a = 0; a < n; ++a) {
    std::vector<int> c_nodes;
    for (int c = 0; c < n; ++c) {
      if (pag->IsEdge(a, c, Mark::kCircle, Mark::kArrow)) c_nodes.push_back(c);
    }
    for (int c : c_nodes) {
      for (int b : PossibleChildren(*pag, a, {c, a})) {
        if (pag->Adjacent(b, c)) continue;
        for (int d : PossibleParents(*pag, c, {a, b, c})) {
          if (FindUncoveredPath(*pag, a, c, b, d, possible_parent).has_value()) {
            pag->SetMark(c, a, Mark::kTail);
            return true;
          }
        }
      }
    }
  }
  return false;
}

bool OrientRule10(Pag* pag) {
  const int n = pag->num_nodes();
  for (int c = 0; c < n; ++c) {
    std::vector<int> a_nodes;
    std::vector<int> bd_nodes;
    for (int v = 0; v < n; ++v) {
      if (v == c) continue;
      if (pag->IsEdge(v, c, Mark::kCircle, Mark::kArrow)) a_nodes.push_back(v);
      if (pag->IsEdge(v, c, Mark::kTail, Mark::kArrow)) bd_nodes.push_back(v);
    }
    if (a_nodes.empty() || bd_nodes.size() < 2) continue;
    for (int a : a_nodes) {
      const std::vector<int> children = PossibleChildren(*pag, a, {a, c});
      if (children.size() < 2) continue;
      for (size_t i = 0; i < bd_nodes.size(); ++i) {
        for (size_t j = i + 1; j < bd_nodes.size(); ++j) {
          const int b = bd_nodes[i];
          const int d = bd_nodes[j];
          // The graph does not change until a tail is written, so each path search is done once.
          std::vector<signed char> path_e(children.size(), -1);
          for (size_t ie = 0; ie < children.size(); ++ie) {
            for (size_t jf = 0; jf < children.size(); ++jf) {
              const int e = children[ie];
              const int f = children[jf];
              if (e == f || pag->Adjacent(e, f)) continue;
              if (path_e[ie] < 0) path_e[ie] = FindUncoveredPath(*pag, a, c, e, b).has_value();
              if (!path_e[ie]) continue;
              if (FindUncoveredPath(*pag, a, c, f, d).has_value()) {
                pag->SetMark(c, a, Mark::kTail);
                return true;
              }
            }
          }
        }
      }
    }
  }
  return false;
}

void MaximallyOrient(std::initializer_list<int> rules, const SeparationSets& sepsets, Pag* pag) {
  for (int rule : rules) {
    if (rule < 1 || rule > kNumRules) {
      std::fprintf(stderr, "MaximallyOrient: rule %d is not in 1..10\n", rule);
      std::abort();
    }
  }
  bool modified = true;
  while (modified) {
    modified = false;
    for (int rule : rules) modified = kRules[rule - 1](sepsets, pag) || modified;
  }
}

}  // namespace avdrl::causal
