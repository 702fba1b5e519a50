// kitetow's benchmark driver for the original C++ code of the paper (amazzoli/Kite_power):
// its 3-D kite (Kite3d) in a 12 m/s constant wind, one thread, random actions, 1 ms steps,
// 250 steps per decision; prints physics steps per CPU second. Build and run: README.md here.
#include "lib/envs/kite.h"
#include <time.h>
#include <cstdio>
#include <cstdlib>
#include <cmath>

// Thin subclass: adds read-only accessors only (no physics override), so that the exact number
// of integrate_trajectory() calls per episode can be recovered from time_sec (time_sec += h per call).
class BenchKite3d : public Kite3d {
public:
    BenchKite3d(const param& p, Wind3d* w, std::mt19937& gen) : Kite3d{p, w, gen} {}
    double sim_time() const { return time_sec; }
    double step_h() const { return h; }
};

static double cpu_now() {
    timespec ts; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char** argv) {
    long n_decisions = (argc > 1) ? atol(argv[1]) : 200000;

    param p;
    p.d["int_steps"] = 0.001;      // h = 1e-3 s
    p.d["decision_time"] = 0.25;   // -> steps_btw_train = 250
    p.d["ep_length"] = 600;        // s  -> 2400 decisions per episode
    p.d["init_theta"] = PI / 4;
    p.d["init_dtheta"] = 0;
    p.d["init_phi"] = 0;
    p.d["init_dphi"] = 0;
    p.vecd["alphas"]    = {8, 12, 14, 16, 18, 20};
    p.vecd["CL_alphas"] = {0.75, 0.9, 1.0, 1.08, 1.1, 1.05};
    p.vecd["CD_alphas"] = {0.07, 0.1, 0.13, 0.18, 0.18, 0.21};
    p.d["init_alpha"] = 5;         // last index (20 deg), as in the authors' notebooks
    {
        vecd banks_deg = {-6, -4, -2, -1, 0, 1, 2, 4, 6};
        vecd banks; for (double b : banks_deg) banks.push_back(b * PI / 180.0);
        p.vecd["banks"] = banks;
    }
    p.d["init_bank"] = 4;          // middle (0 deg)
    p.s["wind_type"] = "const";
    p.d["v_wind_x"] = 12; p.d["v_wind_y"] = 0; p.d["v_wind_z"] = 0;

    std::mt19937 env_gen(12345);
    Wind3d* wind = get_wind3d(p, env_gen);
    BenchKite3d* env = new BenchKite3d(p, wind, env_gen);   // deletes wind in ~Kite3d
    std::cout << "Env: " << env->descr() << "  n_actions=" << env->n_actions() << "\n";

    std::mt19937 act_gen(42);
    std::uniform_int_distribution<int> act_dist(0, env->n_actions() - 1);

    const double h = env->step_h();
    env->reset_state();

    // ---- sanity check (untimed): first episode, print kite height and block x ----
    {
        long checkpoints[] = {1, 10, 100, 400, 1000, 2400};
        int ci = 0; long d = 0;
        bool done = false;
        while (ci < 6 && !done) {
            env_info inf = env->step(act_dist(act_gen), false);
            d++; done = inf.done;
            if (d == checkpoints[ci] || done) {
                const vecd& s = env->state();
                printf("sanity: decision %5ld  t=%7.3f s  kite z=%9.4f  kite y=%9.4f  block x=%10.4f  block vx=%8.4f  done=%d\n",
                       d, env->sim_time(), s[2], s[1], s[9], s[10], (int)done);
                if (d == checkpoints[ci]) ci++;
            }
        }
    }
    env->reset_state();
    act_gen.seed(42);

    // ---- timed run ----
    long long steps_exact = 0;
    long episodes = 0, crashes = 0, tension_errors = 0;
    double checksum = 0;
    double t0 = cpu_now();
    for (long d = 0; d < n_decisions; d++) {
        bool done;
        try {
            env_info inf = env->step(act_dist(act_gen), false);
            checksum += inf.reward;
            done = inf.done;
        } catch (std::runtime_error&) { tension_errors++; done = true; }
        if (done) {
            steps_exact += llround(env->sim_time() / h);
            if (env->state()[2] <= 1.0) crashes++;
            episodes++;
            env->reset_state();
        }
    }
    steps_exact += llround(env->sim_time() / h);
    double t1 = cpu_now();

    double cpu = t1 - t0;
    long long steps_nominal = (long long)n_decisions * 250;
    printf("decisions=%ld  nominal_steps=%lld  exact_integrate_calls=%lld  episodes_ended=%ld (crashes=%ld, tension_errors=%ld)\n",
           n_decisions, steps_nominal, steps_exact, episodes, crashes, tension_errors);
    printf("cpu_time=%.3f s  steps_per_cpu_s=%.4e  ns_per_step=%.2f  (nominal: %.4e steps/s)  checksum=%.6f\n",
           cpu, steps_exact / cpu, 1e9 * cpu / steps_exact, steps_nominal / cpu, checksum);
    delete env;
    return 0;
}
