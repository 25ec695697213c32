#include "scm/graph.hpp"

#include <algorithm>
#include <map>
#include <numeric>
#include <stdexcept>
#include <string_view>
#include <unordered_map>

namespace cpo::scm {

namespace {

/// The graph as integer adjacency lists, built once per query in O(V + E). Nodes are the
/// variables in spec order, then any edge endpoint that is not a declared variable (an Scm built
/// in code need not be validated; such names behave as the old string-based code treated them).
struct IndexedGraph {
  std::vector<std::string_view> names;
  std::unordered_map<std::string_view, int> id;
  std::vector<std::vector<int>> parents, children;

  explicit IndexedGraph(const Scm& scm) : IndexedGraph(scm.variables, scm.edges) {}
  IndexedGraph(const std::vector<Variable>& variables, const std::vector<Edge>& edges) {
    id.reserve(variables.size() * 2 + 1);
    for (const Variable& variable : variables) add(variable.name);
    for (const auto& [from, to] : edges) {
      const int f = add(from), t = add(to);
      children[static_cast<std::size_t>(f)].push_back(t);
      parents[static_cast<std::size_t>(t)].push_back(f);
    }
  }
  int add(const std::string& name) {
    const auto [it, inserted] = id.emplace(name, static_cast<int>(names.size()));
    if (inserted) {
      names.push_back(name);
      parents.emplace_back();
      children.emplace_back();
    }
    return it->second;
  }
  int find(const std::string& name) const {
    const auto it = id.find(name);
    return it == id.end() ? -1 : it->second;
  }
  std::size_t size() const { return names.size(); }
};

/// Marks `seeds` and everything reachable from them along parent (upward) or child links,
/// skipping the edges out of `cut` (-1: none).
std::vector<char> reach(const IndexedGraph& g, const std::vector<int>& seeds, bool upward, int cut = -1) {
  std::vector<char> reached(g.size(), 0);
  std::vector<int> frontier;
  for (const int s : seeds)
    if (!reached[static_cast<std::size_t>(s)]) {
      reached[static_cast<std::size_t>(s)] = 1;
      frontier.push_back(s);
    }
  while (!frontier.empty()) {
    const int node = frontier.back();
    frontier.pop_back();
    if (!upward && node == cut) continue;
    for (const int next : upward ? g.parents[static_cast<std::size_t>(node)] : g.children[static_cast<std::size_t>(node)]) {
      if (upward && next == cut) continue;
      if (!reached[static_cast<std::size_t>(next)]) {
        reached[static_cast<std::size_t>(next)] = 1;
        frontier.push_back(next);
      }
    }
  }
  return reached;
}

/// Bayes-ball (Shachter 1998; Koller & Friedman 2009, Algorithm 3.1): whether some node of Y
/// outside Z has an active trail from a node of X outside Z given Z, in the graph without the
/// edges out of `cut` (-1: none). O(V + E): each node is left at most once in each direction.
bool d_separated_indexed(const IndexedGraph& g, const std::vector<int>& x, const std::vector<char>& in_y,
                         const std::vector<char>& in_z, int cut = -1) {
  std::vector<int> z_nodes;
  for (std::size_t v = 0; v < g.size(); ++v)
    if (in_z[v]) z_nodes.push_back(static_cast<int>(v));
  const std::vector<char> z_ancestor = reach(g, z_nodes, true, cut);  // a collider here is open
  // visited[2v]: v entered from a child (moving up); visited[2v + 1]: entered from a parent.
  std::vector<char> visited(2 * g.size(), 0);
  std::vector<std::pair<int, bool>> stack;  // (node, entered from a child)
  for (const int node : x) stack.emplace_back(node, true);
  while (!stack.empty()) {
    const int node = stack.back().first;  // not a structured binding: Clang 14 (the fuzz build)
    const bool from_child = stack.back().second;  // cannot capture one in the lambdas below
    stack.pop_back();
    const auto v = static_cast<std::size_t>(node);
    char& seen = visited[2 * v + (from_child ? 0 : 1)];
    if (seen) continue;
    seen = 1;
    const bool blocked = in_z[v] != 0;
    if (!blocked && in_y[v]) return false;
    const auto push_parents = [&] {
      for (const int p : g.parents[v])
        if (p != cut) stack.emplace_back(p, true);
    };
    const auto push_children = [&] {
      if (node == cut) return;
      for (const int c : g.children[v]) stack.emplace_back(c, false);
    };
    if (from_child) {
      if (!blocked) {
        push_parents();
        push_children();
      }
    } else {
      if (!blocked) push_children();
      if (z_ancestor[v]) push_parents();
    }
  }
  return true;
}

std::vector<int> require_ids(const IndexedGraph& g, const std::set<std::string>& names) {
  std::vector<int> ids;
  ids.reserve(names.size());
  for (const std::string& name : names) {
    const int id = g.find(name);
    if (id < 0 || id >= static_cast<int>(g.size())) throw std::invalid_argument("unknown SCM variable '" + name + "'");
    ids.push_back(id);
  }
  return ids;
}

/// Declared variables only (require_ids accepts stray edge endpoints, which variable_index does not).
std::vector<int> require_variables(const Scm& scm, const IndexedGraph& g, const std::set<std::string>& names) {
  std::vector<int> ids = require_ids(g, names);
  for (std::size_t i = 0; i < ids.size(); ++i)
    if (ids[i] >= static_cast<int>(scm.variables.size()))
      throw std::invalid_argument("unknown SCM variable '" + *std::next(names.begin(), static_cast<long>(i)) + "'");
  return ids;
}

std::vector<char> mark(std::size_t n, const std::vector<int>& ids) {
  std::vector<char> marked(n, 0);
  for (const int id : ids) marked[static_cast<std::size_t>(id)] = 1;
  return marked;
}

std::set<std::string> names_of(const IndexedGraph& g, const std::vector<char>& marked) {
  std::set<std::string> out;
  for (std::size_t v = 0; v < g.size(); ++v)
    if (marked[v]) out.emplace(g.names[v]);
  return out;
}

std::set<std::string> closure(const Scm& scm, const std::set<std::string>& nodes, bool upward) {
  IndexedGraph g(scm);
  std::vector<int> seeds;
  std::set<std::string> unknown;  // names that are no node: returned as given, like the seeds
  for (const std::string& name : nodes) {
    const int id = g.find(name);
    if (id < 0) unknown.insert(name);
    else seeds.push_back(id);
  }
  std::set<std::string> out = names_of(g, reach(g, seeds, upward));
  out.insert(unknown.begin(), unknown.end());
  return out;
}

bool backdoor_indexed(const IndexedGraph& g, int treatment, int outcome, const std::vector<int>& z) {
  const std::vector<char> forbidden = reach(g, {treatment}, false);
  for (const int node : z)
    if (forbidden[static_cast<std::size_t>(node)]) return false;
  // Back-door paths are the paths that survive removing the treatment's outgoing edges.
  return d_separated_indexed(g, {treatment}, mark(g.size(), {outcome}), mark(g.size(), z), treatment);
}

/// Union-find with path halving and union by size.
struct DisjointSets {
  std::vector<int> parent, size;
  explicit DisjointSets(std::size_t n) : parent(n), size(n, 1) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int a) {
    while (parent[static_cast<std::size_t>(a)] != a) {
      parent[static_cast<std::size_t>(a)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(a)])];
      a = parent[static_cast<std::size_t>(a)];
    }
    return a;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (size[static_cast<std::size_t>(a)] < size[static_cast<std::size_t>(b)]) std::swap(a, b);
    parent[static_cast<std::size_t>(b)] = a;
    size[static_cast<std::size_t>(a)] += size[static_cast<std::size_t>(b)];
  }
};

}  // namespace

std::set<std::string> ancestors(const Scm& scm, const std::set<std::string>& nodes) { return closure(scm, nodes, true); }

std::set<std::string> descendants(const Scm& scm, const std::set<std::string>& nodes) {
  return closure(scm, nodes, false);
}

bool d_separated(const Scm& scm, const std::set<std::string>& x, const std::set<std::string>& y,
                 const std::set<std::string>& z) {
  const IndexedGraph g(scm);
  const std::vector<int> xs = require_variables(scm, g, x);
  const std::vector<int> ys = require_variables(scm, g, y);
  const std::vector<int> zs = require_variables(scm, g, z);
  return d_separated_indexed(g, xs, mark(g.size(), ys), mark(g.size(), zs));
}

bool is_backdoor_set(const Scm& scm, const std::string& treatment, const std::string& outcome,
                     const std::set<std::string>& z) {
  const IndexedGraph g(scm);
  const std::vector<int> ends = require_variables(scm, g, {treatment, outcome});
  const std::vector<int> zs = require_variables(scm, g, z);
  return backdoor_indexed(g, g.find(treatment), g.find(outcome), zs);
}

std::optional<std::vector<std::string>> adjustment_set(const Scm& scm, const std::string& treatment,
                                                       const std::string& outcome) {
  const IndexedGraph g(scm);
  require_variables(scm, g, {treatment, outcome});
  if (treatment == outcome) throw std::invalid_argument("treatment and outcome must differ");
  const int t = g.find(treatment), y = g.find(outcome);
  const std::size_t n = g.size();
  // The candidates: the observed non-descendants of the treatment that are ancestors of
  // treatment or outcome, in spec order. If any back-door set exists, they form one.
  const std::vector<char> relevant = reach(g, {t, y}, true);
  const std::vector<char> forbidden = reach(g, {t}, false);
  std::vector<int> candidates;
  std::vector<char> in_z(n, 0);
  for (std::size_t v = 0; v < scm.variables.size(); ++v)
    if (scm.variables[v].role != VariableRole::latent && static_cast<int>(v) != y && relevant[v] && !forbidden[v]) {
      candidates.push_back(static_cast<int>(v));
      in_z[v] = 1;
    }
  // Every Z below lies in An(T ∪ Y), which is also An(T ∪ Y) once T's outgoing edges are cut
  // (an ancestor of Y through T is an ancestor of T), so by Lauritzen's criterion Z is a back-door
  // set iff it separates T from Y in one fixed undirected graph M: the moral graph of that
  // ancestral set in the back-door graph. M's marriages are not built pairwise: each child with
  // two or more parents gets a hub node adjacent to its parents (a path through the hub is a
  // marriage edge), keeping M at O(V + E) edges.
  //
  // The answer is the old one, exactly: start from all candidates and, in spec order, drop each
  // one whose removal keeps T and Y apart. With the components of M - Z in a union-find, v can
  // be dropped iff its neighbours outside Z do not touch both T's and Y's component; dropping it
  // joins v to them. Each step costs v's degree, so the whole pruning is O((V + E) α(V)).
  std::vector<std::vector<int>> neighbours(n);
  std::size_t hubs = 0;
  std::vector<int> hub_of(n, -1);
  for (std::size_t v = 0; v < n; ++v) {
    if (!relevant[v]) continue;
    std::size_t kept_parents = 0;
    for (const int p : g.parents[v])
      if (p != t) ++kept_parents;
    if (kept_parents >= 2) hub_of[v] = static_cast<int>(n + hubs++);
  }
  neighbours.resize(n + hubs);
  for (std::size_t v = 0; v < n; ++v) {
    if (!relevant[v]) continue;
    for (const int p : g.parents[v]) {
      if (p == t) continue;  // the back-door graph has no edge out of the treatment
      neighbours[v].push_back(p);
      neighbours[static_cast<std::size_t>(p)].push_back(static_cast<int>(v));
      if (hub_of[v] >= 0) {
        neighbours[static_cast<std::size_t>(hub_of[v])].push_back(p);
        neighbours[static_cast<std::size_t>(p)].push_back(hub_of[v]);
      }
    }
  }
  DisjointSets components(n + hubs);
  for (std::size_t v = 0; v < n + hubs; ++v) {
    if (v < n && (!relevant[v] || in_z[v])) continue;
    for (const int u : neighbours[v])
      if (u > static_cast<int>(v) && !(u < static_cast<int>(n) && in_z[static_cast<std::size_t>(u)]))
        components.unite(static_cast<int>(v), u);
  }
  if (components.find(t) == components.find(y)) return std::nullopt;
  for (const int v : candidates) {
    bool touches_t = false, touches_y = false;
    const int root_t = components.find(t), root_y = components.find(y);
    for (const int u : neighbours[static_cast<std::size_t>(v)]) {
      if (u < static_cast<int>(n) && in_z[static_cast<std::size_t>(u)]) continue;
      const int root = components.find(u);
      touches_t = touches_t || root == root_t;
      touches_y = touches_y || root == root_y;
    }
    if (touches_t && touches_y) continue;  // needed: without v, T and Y meet
    in_z[static_cast<std::size_t>(v)] = 0;
    for (const int u : neighbours[static_cast<std::size_t>(v)])
      if (!(u < static_cast<int>(n) && in_z[static_cast<std::size_t>(u)])) components.unite(v, u);
  }
  std::vector<std::string> result;
  for (const int v : candidates)
    if (in_z[static_cast<std::size_t>(v)]) result.emplace_back(g.names[static_cast<std::size_t>(v)]);
  return result;
}

int structural_hamming_distance(const std::vector<Edge>& a, const std::vector<Edge>& b) {
  // Each pair under its sorted names, with the orientation (or both, in a graph with a 2-cycle).
  const auto oriented = [](const std::vector<Edge>& edges) {
    std::map<Edge, std::set<Edge>> pairs;
    for (const Edge& edge : edges) pairs[std::minmax(edge.first, edge.second)].insert(edge);
    return pairs;
  };
  const std::map<Edge, std::set<Edge>> in_a = oriented(a), in_b = oriented(b);
  int distance = 0;
  for (const auto& [pair, edges] : in_a) {
    const auto other = in_b.find(pair);
    if (other == in_b.end() || other->second != edges) ++distance;
  }
  for (const auto& [pair, edges] : in_b)
    if (in_a.count(pair) == 0) ++distance;
  return distance;
}

}  // namespace cpo::scm
