// Loading launch files: every feature, and every kind of bad file with its location and hint.
#include <gtest/gtest.h>

#include <map>

#include "launch_test_util.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/launch/launch_file.hpp"

namespace modelcap {
namespace {

using testing::binDir;
using testing::TempDir;
using Pairs = std::vector<std::pair<std::string, std::string>>;

LoadOptions testOptions(std::map<std::string, std::string> env = {}) {
  LoadOptions o;
  o.binDirs = {binDir()};
  o.searchSelfDir = false;
  o.searchPath = false;
  o.getEnv = [env](const std::string& name) -> std::optional<std::string> {
    auto it = env.find(name);
    if (it == env.end()) return std::nullopt;
    return it->second;
  };
  return o;
}

TEST(LaunchFile, ParsesEveryFeature) {
  TempDir dir;
  const std::string path = dir.write("main.yaml", R"Y(# every feature at once
args:
  - name: fps
    default: "25"
    description: frames per second
  - name: subject
master:
  address: tcp://127.0.0.1:12000
machines:
  - name: lab1
    address: 10.0.0.1
    default: true
  - name: lab2
    host: 10.0.0.2
nodes:
  - executable: launch_test_child
    name: camera
    parameters:
      fps: $(arg fps)
      views: [front, left]
      label: $(env LABEL studio)
      home: $(env HOME)
    remaps:
      /camera/front/image: /cam0
    args: [--say, "$(arg subject)", "cost $$(not a substitution)"]
    env:
      FOO: bar
    respawn: {delay: 0.5, backoff: 3, max_restarts: 4, max_delay: 2}
    required: true
    machine: lab2
  - executable: launch_test_child
    name: seg
    respawn: true
  - executable: launch_test_child
)Y");
  auto plan = loadLaunchFile(path, {{"subject", "anna"}}, testOptions({{"HOME", "/home/x"}}));
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  EXPECT_EQ(plan->file, path);
  ASSERT_EQ(plan->args.size(), 2u);
  EXPECT_EQ(plan->args[0].name, "fps");
  EXPECT_EQ(plan->args[0].value, "25");
  EXPECT_EQ(plan->args[0].description, "frames per second");
  EXPECT_FALSE(plan->args[1].defaultValue.has_value());
  EXPECT_EQ(plan->args[1].value, "anna");
  EXPECT_EQ(plan->master.address, "tcp://127.0.0.1:12000");
  EXPECT_EQ(plan->master.start, MasterStart::kAuto);
  ASSERT_EQ(plan->machines.size(), 2u);
  EXPECT_EQ(plan->machines[1].address, "10.0.0.2");
  EXPECT_TRUE(plan->machines[0].isDefault);

  ASSERT_EQ(plan->nodes.size(), 3u);
  const NodeSpec& cam = plan->nodes[0];
  EXPECT_EQ(cam.name, "camera");
  EXPECT_EQ(cam.executablePath, binDir() + "/launch_test_child");
  EXPECT_EQ(
      cam.parameters,
      (Pairs{{"fps", "25"}, {"views", "[front,left]"}, {"label", "studio"}, {"home", "/home/x"}}));
  EXPECT_EQ(cam.remaps, (Pairs{{"/camera/front/image", "/cam0"}}));
  EXPECT_EQ(cam.extraArgs,
            (std::vector<std::string>{"--say", "anna", "cost $(not a substitution)"}));
  EXPECT_EQ(cam.env, (Pairs{{"MODELCAP_MASTER", "tcp://127.0.0.1:12000"},
                            {"MODELCAP_HOST", "10.0.0.2"},
                            {"FOO", "bar"}}));
  EXPECT_TRUE(cam.respawn.enabled);
  EXPECT_DOUBLE_EQ(cam.respawn.delaySec, 0.5);
  EXPECT_DOUBLE_EQ(cam.respawn.backoff, 3.0);
  EXPECT_DOUBLE_EQ(cam.respawn.maxDelaySec, 2.0);
  EXPECT_EQ(cam.respawn.maxRestarts, 4);
  EXPECT_TRUE(cam.required);
  EXPECT_EQ(cam.machine, "lab2");
  EXPECT_EQ(cam.location.line, 16);
  EXPECT_EQ(cam.location.column, 5);
  EXPECT_EQ(cam.argv,
            (std::vector<std::string>{
                binDir() + "/launch_test_child", "--name", "camera", "--master",
                "tcp://127.0.0.1:12000", "--param", "fps=25", "--param", "views=[front,left]",
                "--param", "label=studio", "--param", "home=/home/x", "--remap",
                "/camera/front/image:=/cam0", "--say", "anna", "cost $(not a substitution)"}));

  const NodeSpec& seg = plan->nodes[1];
  EXPECT_EQ(seg.machine, "lab1");  // the default machine
  EXPECT_TRUE(seg.respawn.enabled);
  EXPECT_EQ(seg.respawn.maxRestarts, -1);
  EXPECT_DOUBLE_EQ(seg.respawn.delaySec, 1.0);
  EXPECT_FALSE(seg.required);
  EXPECT_EQ(seg.env,
            (Pairs{{"MODELCAP_MASTER", "tcp://127.0.0.1:12000"}, {"MODELCAP_HOST", "10.0.0.1"}}));
  // A node without a name is named after its executable.
  EXPECT_EQ(plan->nodes[2].name, "launch_test_child");
}

TEST(LaunchFile, MasterAddressFollowsItsMachineOrTheEnvironment) {
  TempDir dir;
  const std::string onMachine = dir.write("a.yaml", R"(machines:
  - name: lab1
    address: 192.168.1.10
    master: true
)");
  auto a = loadLaunchFile(onMachine, {}, testOptions({{"MODELCAP_MASTER", "tcp://x:1"}}));
  ASSERT_TRUE(a.isOk()) << a.status().toString();
  EXPECT_EQ(a->master.address, "tcp://192.168.1.10:11411");
  EXPECT_EQ(a->master.machine, "lab1");

  const std::string empty = dir.write("b.yaml", "");
  auto b = loadLaunchFile(empty, {}, testOptions({{"MODELCAP_MASTER", "tcp://x:1"}}));
  ASSERT_TRUE(b.isOk()) << b.status().toString();
  EXPECT_EQ(b->master.address, "tcp://x:1");
  auto c = loadLaunchFile(empty, {}, testOptions());
  ASSERT_TRUE(c.isOk());
  EXPECT_EQ(c->master.address, "tcp://127.0.0.1:11411");
}

TEST(LaunchFile, IncludeWithArgsAndNamespace) {
  TempDir dir;
  dir.write("sub/studio.yaml", R"(args:
  - name: view
  - name: fps
    default: "25"
master:
  address: tcp://127.0.0.1:9  # ignored when included
nodes:
  - executable: launch_test_child
    name: camera
    parameters: {view: $(arg view), fps: $(arg fps)}
    remaps: {/camera/image: /camera/$(arg view)/image}
)");
  const std::string path = dir.write("main.yaml", R"(args:
  - name: fps
    default: "30"
include:
  - file: sub/studio.yaml
    namespace: studio_a
    args: {view: front, fps: $(arg fps)}
  - file: sub/studio.yaml
    namespace: /studio_b
    args: {view: back}
)");
  auto plan = loadLaunchFile(path, {}, testOptions());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  EXPECT_EQ(plan->master.address, "tcp://127.0.0.1:11411");
  ASSERT_EQ(plan->nodes.size(), 2u);
  const NodeSpec& a = plan->nodes[0];
  EXPECT_EQ(a.name, "/studio_a/camera");
  EXPECT_EQ(a.parameters, (Pairs{{"view", "front"}, {"fps", "30"}}));
  EXPECT_EQ(a.remaps, (Pairs{{"/studio_a/camera/image", "/studio_a/camera/front/image"}}));
  EXPECT_EQ(a.location.file, dir.path() + "/sub/studio.yaml");
  const NodeSpec& b = plan->nodes[1];
  EXPECT_EQ(b.name, "/studio_b/camera");
  EXPECT_EQ(b.parameters, (Pairs{{"view", "back"}, {"fps", "25"}}));
  EXPECT_EQ((std::vector<std::string>(b.argv.begin() + 1, b.argv.begin() + 5)),
            (std::vector<std::string>{"--name", "/studio_b/camera", "--namespace", "/studio_b"}));
}

TEST(LaunchFile, GroupsPrefixNamesAndTopics) {
  TempDir dir;
  const std::string path = dir.write("main.yaml", R"(machines:
  - name: lab1
group:
  - namespace: /studio_a
    machine: lab1
    nodes:
      - executable: launch_test_child
        name: camera
        remaps: {/silhouette/front: /seg/front, /clock: //clock, image: raw}
    group:
      namespace: inner
      nodes:
        - executable: launch_test_child
          name: tracker
  - namespace: studio_b
    nodes:
      - executable: launch_test_child
        name: camera
nodes:
  - executable: launch_test_child
    name: camera
)");
  auto plan = loadLaunchFile(path, {}, testOptions());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  std::vector<std::string> names;
  for (const auto& n : plan->nodes) names.push_back(n.name + "@" + n.machine);
  EXPECT_EQ(names,
            (std::vector<std::string>{"/studio_a/camera@lab1", "/studio_a/inner/tracker@lab1",
                                      "/studio_b/camera@", "camera@"}));
  EXPECT_EQ(plan->nodes[0].remaps, (Pairs{{"/studio_a/silhouette/front", "/studio_a/seg/front"},
                                          {"/studio_a/clock", "/clock"},
                                          {"/studio_a/image", "/studio_a/raw"}}));
  EXPECT_EQ(plan->nodes[1].nameSpace, "/studio_a/inner");
  EXPECT_EQ(plan->nodes[1].baseName, "tracker");
  const auto& argv = plan->nodes[1].argv;
  EXPECT_EQ((std::vector<std::string>(argv.begin() + 1, argv.begin() + 5)),
            (std::vector<std::string>{"--name", "/studio_a/inner/tracker", "--namespace",
                                      "/studio_a/inner"}));
  // The top-level node has no namespace flag at all.
  EXPECT_EQ(std::count(plan->nodes[3].argv.begin(), plan->nodes[3].argv.end(), "--namespace"), 0);
}

TEST(LaunchFile, MachineFilterSelectsNodesAndMaster) {
  TempDir dir;
  const std::string path = dir.write("lab.yaml", R"(machines:
  - name: lab1
    address: 10.0.0.1
    master: true
    default: true
  - name: lab2
    address: 10.0.0.2
nodes:
  - executable: launch_test_child
    name: a
  - executable: modelcap-not-built-here
    name: b
    machine: lab2
  - executable: launch_test_child
    name: c
    machine: lab1
)");
  // Only the nodes that would start here need their executables.
  LoadOptions o = testOptions();
  o.machine = "lab1";
  auto plan = loadLaunchFile(path, {}, o);
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  EXPECT_TRUE(plan->nodes[1].executablePath.empty());
  EXPECT_EQ(plan->nodes[1].argv[0], "modelcap-not-built-here");
  std::vector<std::string> here;
  for (const NodeSpec* n : selectNodes(*plan, "lab1")) here.push_back(n->name);
  EXPECT_EQ(here, (std::vector<std::string>{"a", "c"}));
  ASSERT_EQ(selectNodes(*plan, "lab2").size(), 1u);
  EXPECT_EQ(selectNodes(*plan, "lab2")[0]->name, "b");
  EXPECT_EQ(selectNodes(*plan, "").size(), 3u);
  EXPECT_TRUE(masterRunsHere(*plan, "lab1"));
  EXPECT_FALSE(masterRunsHere(*plan, "lab2"));
  EXPECT_TRUE(masterRunsHere(*plan, ""));
  EXPECT_EQ(plan->master.address, "tcp://10.0.0.1:11411");

  o.machine = "lab2";
  auto bad = loadLaunchFile(path, {}, o);
  ASSERT_FALSE(bad.isOk());
  EXPECT_TRUE(startsWith(bad.status().message(), path + ":11:17: error: executable "))
      << bad.status().message();
}

TEST(LaunchFile, ValidationModeKeepsMissingExecutables) {
  TempDir dir;
  // A node that does not exist anywhere (modelcap-camera does now, in build/bin).
  const std::string path = dir.write("main.yaml", R"(nodes:
  - executable: modelcap-no-such-node
)");
  LoadOptions o = testOptions();
  o.requireExecutables = false;
  auto plan = loadLaunchFile(path, {}, o);
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  EXPECT_EQ(plan->nodes[0].name, "no_such_node");  // a derived name uses _ for -
  EXPECT_TRUE(plan->nodes[0].executablePath.empty());
  EXPECT_NE(formatPlan(*plan).find("no_such_node [executable not found]"), std::string::npos);
}

TEST(LaunchFile, ParseLaunchArgs) {
  auto ok = parseLaunchArgs({"a:=1", "b:=", "c:=x:=y"});
  ASSERT_TRUE(ok.isOk());
  EXPECT_EQ(*ok, (std::map<std::string, std::string>{{"a", "1"}, {"b", ""}, {"c", "x:=y"}}));
  EXPECT_FALSE(parseLaunchArgs({"a=1"}).isOk());
  EXPECT_FALSE(parseLaunchArgs({":=1"}).isOk());
  EXPECT_FALSE(parseLaunchArgs({"a:=1", "a:=2"}).isOk());
}

TEST(LaunchFile, FormatPlanText) {
  TempDir dir;
  const std::string path = dir.write("main.yaml", R"(args:
  - name: view
    default: front
    description: which camera
machines:
  - name: lab1
    address: 10.0.0.1
    master: true
group:
  namespace: studio_a
  nodes:
    - executable: launch_test_child
      name: camera
      machine: lab1
      parameters: {view: $(arg view), title: "a b"}
      env: {GREETING: hello world}
      respawn: {delay: 0.25, max_restarts: 3}
      required: true
)");
  auto plan = loadLaunchFile(path, {{"view", "left"}}, testOptions());
  ASSERT_TRUE(plan.isOk()) << plan.status().toString();
  const std::string exe = binDir() + "/launch_test_child";
  const std::string expected = "launch file: " + path + "\n" +
                               "args:\n"
                               "  view = left  (default front)  # which camera\n"
                               "master: tcp://10.0.0.1:11411 on machine lab1 (start: auto)\n"
                               "machines:\n"
                               "  lab1 address 10.0.0.1 [master]\n"
                               "nodes (1):\n"
                               "  /studio_a/camera [machine lab1] [required] [respawn delay "
                               "0.25s backoff 2 max_delay 30s max_restarts 3]\n"
                               "    argv: " +
                               exe +
                               " --name /studio_a/camera --namespace /studio_a --master "
                               "tcp://10.0.0.1:11411 --param view=left --param 'title=a b'\n"
                               "    env: MODELCAP_MASTER=tcp://10.0.0.1:11411 "
                               "MODELCAP_HOST=10.0.0.1 GREETING='hello world'\n"
                               "    from: " +
                               path + ":12:7\n";
  EXPECT_EQ(formatPlan(*plan), expected);
  const std::string other = formatPlan(*plan, "lab2");
  EXPECT_NE(other.find("nodes (0 on machine lab2):\n"), std::string::npos) << other;
  EXPECT_NE(other.find("[elsewhere]"), std::string::npos) << other;
}

// ---- bad files -------------------------------------------------------------------------

struct BadCase {
  std::string name;
  std::map<std::string, std::string> files;  // main.yaml and whatever it includes
  std::map<std::string, std::string> args;
  std::string where;    // "FILE:LINE:COLUMN" relative to the temp dir
  std::string message;  // a substring of the error line
  std::string hint;     // a substring of the hint
};

void PrintTo(const BadCase& c, std::ostream* os) {
  *os << c.name;
}

class BadFile : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadFile, NamesFileLineColumnAndHint) {
  const BadCase& c = GetParam();
  TempDir dir;
  for (const auto& [name, text] : c.files) dir.write(name, text);
  auto plan = loadLaunchFile(dir.path() + "/main.yaml", c.args, testOptions());
  ASSERT_FALSE(plan.isOk());
  const std::string& msg = plan.status().message();
  EXPECT_TRUE(startsWith(msg, dir.path() + "/" + c.where + ": error: ")) << msg;
  EXPECT_NE(msg.find(c.message), std::string::npos) << msg;
  EXPECT_NE(msg.find("\n  hint: " + c.hint), std::string::npos) << msg;
}

const BadCase kBadCases[] = {
    {"UnknownNodeKey",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    parmeters: {a: 1}\n"}},
     {},
     "main.yaml:3:5",
     "unknown key 'parmeters' in a node",
     "did you mean 'parameters'?"},
    {"UnknownTopLevelKey",
     {{"main.yaml", "node:\n  - executable: launch_test_child\n"}},
     {},
     "main.yaml:1:1",
     "unknown key 'node' in the launch file",
     "did you mean 'nodes'?"},
    {"UnknownKeyFarFromAll",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    zzzzzzzz: 1\n"}},
     {},
     "main.yaml:3:5",
     "unknown key 'zzzzzzzz'",
     "allowed keys: 'executable', 'name'"},
    {"WrongTypeBool",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    required: maybe\n"}},
     {},
     "main.yaml:3:15",
     "'required' must be true or false, not 'maybe'",
     "write true or false"},
    {"WrongTypeNodes",
     {{"main.yaml", "nodes: {a: 1}\n"}},
     {},
     "main.yaml:1:8",
     "'nodes' must be a list, not a map",
     "write each node as"},
    {"WrongTypeParameterMap",
     {{"main.yaml",
       "nodes:\n  - executable: launch_test_child\n    parameters:\n      a: {b: 1}\n"}},
     {},
     "main.yaml:4:10",
     "parameter 'a' must be a value or a list, not a map",
     "flatten it: 'a.SUBKEY: VALUE'"},
    {"WrongTypeDelay",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    respawn: {delay: soon}\n"}},
     {},
     "main.yaml:3:22",
     "'delay' must be a number >= 0, not 'soon'",
     "write a plain number"},
    {"WrongTypeArgs",
     {{"main.yaml", "args:\n  studio: a\n"}},
     {{"studio", "b"}},
     "main.yaml:2:3",
     "'args' must be a list, not a map",
     "write each argument as '- name: NAME'"},
    {"MissingExecutableKey",
     {{"main.yaml", "nodes:\n  - name: camera\n"}},
     {},
     "main.yaml:2:5",
     "a node needs an 'executable'",
     "add 'executable: modelcap-NODE'"},
    {"ExecutableNotFound",
     {{"main.yaml", "nodes:\n  - executable: launch_test_chld\n"}},
     {},
     "main.yaml:2:17",
     "executable 'launch_test_chld' of node 'launch_test_chld' not found: looked in ",
     "did you mean 'launch_test_child'?"},
    {"UnknownCommandLineArg",
     {{"main.yaml", "args:\n  - name: studio\n    default: a\n"}},
     {{"stdio", "b"}},
     "main.yaml:2:3",
     "the command line gives argument 'stdio' (stdio:=b), which the file does not declare",
     "did you mean 'studio'?"},
    {"UnknownCommandLineArgNoArgs",
     {{"main.yaml", "nodes: []\n"}},
     {{"x", "1"}},
     "main.yaml:1:1",
     "the command line gives argument 'x' (x:=1)",
     "declared arguments: (none)"},
    {"MissingRequiredArg",
     {{"main.yaml", "args:\n  - name: subject\n    description: who\n"}},
     {},
     "main.yaml:2:11",
     "required argument 'subject' is not given",
     "pass subject:=VALUE on the command line"},
    {"MissingRequiredArgOfInclude",
     {{"main.yaml", "include:\n  - file: sub.yaml\n"}, {"sub.yaml", "args:\n  - name: view\n"}},
     {},
     "sub.yaml:2:11",
     "required argument 'view' is not given",
     "pass it from the include: 'args: {view: VALUE}'"},
    {"UnknownArgOfInclude",
     {{"main.yaml", "include:\n  - file: sub.yaml\n    args: {veiw: front}\n"},
      {"sub.yaml", "args:\n  - name: view\n"}},
     {},
     "main.yaml:3:12",
     "argument 'veiw' is not declared by",
     "did you mean 'view'?"},
    {"IncludeCycle",
     {{"main.yaml", "include:\n  - file: b.yaml\n"},
      {"b.yaml", "include:\n  - file: ./main.yaml\n"}},
     {},
     "b.yaml:2:11",
     "include cycle: main.yaml -> b.yaml -> main.yaml",
     "remove one of these includes"},
    {"IncludeMissingFile",
     {{"main.yaml", "include:\n  - file: nope.yaml\n"}},
     {},
     "main.yaml:2:11",
     "cannot read included file",
     "the path is relative to the including file's folder"},
    {"DuplicateNodeName",
     {{"main.yaml",
       "nodes:\n  - executable: launch_test_child\n    name: cam\n"
       "  - executable: launch_test_child\n    name: cam\n"}},
     {},
     "main.yaml:5:11",
     "duplicate node name 'cam' (first at ",
     "give one of them another 'name'"},
    {"DuplicateNodeNameAcrossIncludes",
     {{"main.yaml",
       "include: [sub.yaml]\nnodes:\n  - executable: launch_test_child\n"
       "    name: cam\n"},
      {"sub.yaml", "nodes:\n  - executable: launch_test_child\n    name: cam\n"}},
     {},
     "main.yaml:4:11",
     "duplicate node name 'cam' (first at ",
     "give one of them another 'name', or put them in groups"},
    {"UnterminatedSubstitution",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    args: [\"$(arg studio\"]\n"}},
     {},
     "main.yaml:3:12",
     "unterminated substitution in '$(arg studio'",
     "close it with ')'"},
    {"UnknownSubstitution",
     {{"main.yaml",
       "args:\n  - name: s\n    default: x\nnodes:\n"
       "  - executable: launch_test_child\n    name: $(ar s)\n"}},
     {},
     "main.yaml:6:11",
     "unknown substitution '$(ar s)'",
     "did you mean 'arg'?"},
    {"UndeclaredArgSubstitution",
     {{"main.yaml",
       "args:\n  - name: studio\n    default: a\nnodes:\n"
       "  - executable: launch_test_child\n    args: [$(arg stduio)]\n"}},
     {},
     "main.yaml:6:12",
     "unknown argument 'stduio' in '$(arg stduio)'",
     "did you mean 'studio'?"},
    {"UnsetEnvWithoutDefault",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    env: {A: $(env NOPE)}\n"}},
     {},
     "main.yaml:3:14",
     "environment variable 'NOPE' is not set",
     "set it, or give a default: $(env NOPE DEFAULT)"},
    {"ArgSubstitutionWithTwoNames",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    name: $(arg a b)\n"}},
     {},
     "main.yaml:3:11",
     "malformed substitution '$(arg a b)'",
     "$(arg NAME) takes exactly one name"},
    {"UnknownMachine",
     {{"main.yaml",
       "machines:\n  - name: lab1\nnodes:\n  - executable: launch_test_child\n"
       "    machine: lab3\n"}},
     {},
     "main.yaml:5:14",
     "unknown machine 'lab3'",
     "did you mean 'lab1'?"},
    {"BadNamespace",
     {{"main.yaml", "group:\n  namespace: studio a\n  nodes: []\n"}},
     {},
     "main.yaml:2:14",
     "bad namespace 'studio a'",
     "write /name or /a/b"},
    {"DuplicateYamlKey",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n    name: a\n    name: b\n"}},
     {},
     "main.yaml:4:5",
     "duplicate key 'name' in a node",
     "keep only one of them"},
    {"BadMasterStart",
     {{"main.yaml", "master:\n  start: nevr\n"}},
     {},
     "main.yaml:2:10",
     "'start' must be auto or never, not 'nevr'",
     "did you mean 'never'?"},
    {"YamlSyntax",
     {{"main.yaml", "nodes:\n  - executable: launch_test_child\n   name: x\n"}},
     {},
     "main.yaml:3:4",
     "YAML syntax error",
     "check indentation"},
};

INSTANTIATE_TEST_SUITE_P(LaunchFile, BadFile, ::testing::ValuesIn(kBadCases),
                         [](const ::testing::TestParamInfo<BadCase>& i) { return i.param.name; });

TEST(LaunchFile, ErrorsInIncludedFilesNameTheIncludeSite) {
  TempDir dir;
  dir.write("sub.yaml", "nodes:\n  - executable: launch_test_child\n    remap: {}\n");
  const std::string path = dir.write("main.yaml",
                                     "group:\n  namespace: a\n  include:\n"
                                     "    - file: sub.yaml\n");
  auto plan = loadLaunchFile(path, {}, testOptions());
  ASSERT_FALSE(plan.isOk());
  const std::string& msg = plan.status().message();
  EXPECT_TRUE(startsWith(msg, dir.path() + "/sub.yaml:3:5: error: unknown key 'remap'")) << msg;
  EXPECT_NE(msg.find("hint: did you mean 'remaps'?"), std::string::npos) << msg;
  EXPECT_NE(msg.find("\n  included from " + path + ":4:13"), std::string::npos) << msg;
}

}  // namespace
}  // namespace modelcap
