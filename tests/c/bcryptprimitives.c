/* Test-only stand-in for Windows' bcryptprimitives.dll, which Debian's Wine 8.0 lacks (it came
 * with Wine 8.13). Rust's standard library takes its random seeds (HashMap keys) from
 * ProcessPrng there, on Windows 10 and later; this provides ProcessPrng through
 * BCryptGenRandom. Built by tests/win64.rs beside the test host, never packed in an FMU. */
#include <windows.h>
#include <bcrypt.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG n = len > 0x40000000 ? 0x40000000 : (ULONG)len;
        if (BCryptGenRandom(NULL, data, n, BCRYPT_USE_SYSTEM_PREFERRED_RNG) != 0) return FALSE;
        data += n;
        len -= n;
    }
    return TRUE;
}
