// law_batch.cpp: the dlsm law C API from C++. Builds the PMMA RD-F law, evaluates 8 bonds in one
// dlsm_law_eval_batch call and checks the results bit for bit against dlsm_law_eval one at a time.
#include "dlsm.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>

static void check(dlsm_status st, const char *what) {
    if (st == DLSM_STATUS_OK) return;
    char msg[1024];
    size_t need = 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    std::fprintf(stderr, "law_batch_cpp: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    std::exit(1);
}

int main() {
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_law *law = nullptr;
    check(dlsm_law_new_from_material(DLSM_LAW_RDF, 2.204e5, 3.09e9, 75e6, 300.0, 1e-4, 0.0, 0.536,
                                     &rdf, &law),
          "dlsm_law_new_from_material");
    double us = 0.0;
    check(dlsm_law_params(law, &us, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr),
          "dlsm_law_params");

    const size_t n = 8;
    const double dt = 1e-8;
    // Histories: virgin, pre-loaded at 20 m/s to various u (some past the peak), one broken.
    dlsm_bond_state old[n];
    const double pre[n] = {0.0, 0.2, 0.45, 0.6, 0.9, 1.02, 0.7, 0.0};
    for (size_t i = 0; i < n; ++i) {
        check(dlsm_law_state_init(&old[i]), "dlsm_law_state_init");
        if (pre[i] > 0.0) {
            double f = 0.0;
            check(dlsm_law_eval_rate(law, &old[i], pre[i] * us, 20.0, &f, nullptr, nullptr, &old[i],
                                     nullptr),
                  "dlsm_law_eval_rate");
        }
    }
    old[7].broken = 1;
    old[7].past_peak = 1;
    // New deformations: loading, unloading, compression, breaking.
    const double u[n] = {0.3 * us, 0.25 * us, 0.5 * us, 0.4 * us,
                         0.95 * us, 1.021 * us, -0.1 * us, 0.5 * us};

    dlsm_bond_state new_b[n], new_1[n];
    double f_b[n], f_1[n], t_b[n], t_1[n];
    int32_t k_b[n], k_1[n];
    check(dlsm_law_eval_batch(law, n, old, u, dt, new_b, f_b, t_b, k_b), "dlsm_law_eval_batch");
    int n_broke = 0;
    for (size_t i = 0; i < n; ++i) {
        check(dlsm_law_eval(law, &old[i], u[i], dt, &f_1[i], nullptr, &t_1[i], &new_1[i], &k_1[i]),
              "dlsm_law_eval");
        n_broke += k_1[i];
    }
    const bool same = std::memcmp(f_b, f_1, sizeof f_b) == 0 &&
                      std::memcmp(t_b, t_1, sizeof t_b) == 0 &&
                      std::memcmp(k_b, k_1, sizeof k_b) == 0 &&
                      std::memcmp(new_b, new_1, sizeof new_b) == 0;
    const char *fail = !same          ? "batch and one-at-a-time results differ"
                       : n_broke != 1   ? "expected exactly one bond to break (bond 5)"
                       : f_1[6] >= 0.0  ? "compressed bond 6 carries no contact force"
                       : f_1[7] != 0.0  ? "broken bond 7 carries tension"
                                        : nullptr;
    if (fail) {
        std::fprintf(stderr, "law_batch_cpp: %s\n", fail);
        dlsm_law_free(law);
        return 1;
    }
    // In place (ABI 2): new_state may be old itself, with the same results bit for bit.
    dlsm_bond_state in_place[n];
    double f_i[n];
    int32_t k_i[n];
    std::memcpy(in_place, old, sizeof in_place);
    check(dlsm_law_eval_batch(law, n, in_place, u, dt, in_place, f_i, nullptr, k_i),
          "dlsm_law_eval_batch (in place)");
    if (std::memcmp(in_place, new_1, sizeof in_place) != 0 ||
        std::memcmp(f_i, f_1, sizeof f_i) != 0 || std::memcmp(k_i, k_1, sizeof k_i) != 0) {
        std::fprintf(stderr, "law_batch_cpp: in-place batch differs from one at a time\n");
        dlsm_law_free(law);
        return 1;
    }
    // Outputs overlapping the inputs (force over u) are refused.
    if (dlsm_law_eval_batch(law, n, old, u, dt, new_b, const_cast<double *>(u), nullptr,
                            nullptr) != DLSM_STATUS_INVALID_ARGUMENT) {
        std::fprintf(stderr, "law_batch_cpp: force aliasing u not refused\n");
        dlsm_law_free(law);
        return 1;
    }
    dlsm_law_free(law);
    std::printf("law_batch_cpp: OK\n");
    return 0;
}
