/*
 * commserver's ns-3 reference for the error-rate formulas (issue 28): ns-3 3.37's own chunk
 * success rates, printed from Debian's libns3-dev so commserver's ports can be compared
 * to the library value for value.  Built and run by scripts/validate-ns3; its output is
 * tests/core/data/ns3_error_rates.csv.
 *
 * Rows: model,rate_mbps,snr_db,nbits,success
 *   nist    NistErrorRateModel::GetChunkSuccessRate for the 802.11a OFDM rates (20 MHz)
 *   dsss    ErrorRateModel::GetChunkSuccessRate's DSSS branch (DsssErrorRateModel; this
 *           build has GSL, so 5.5 and 11 Mb/s are the CCK integrals)
 *   lrwpan  LrWpanErrorModel::GetChunkSuccessRate (802.15.4 2.4 GHz O-QPSK), rate 0.25
 */

#include "ns3/core-module.h"
#include "ns3/dsss-error-rate-model.h"
#include "ns3/lr-wpan-error-model.h"
#include "ns3/nist-error-rate-model.h"
#include "ns3/ofdm-phy.h"
#include "ns3/wifi-tx-vector.h"

#include <cmath>
#include <cstdio>

using namespace ns3;

int
main(int argc, char* argv[])
{
    CommandLine cmd(__FILE__);
    cmd.Parse(argc, argv);
    std::printf("model,rate_mbps,snr_db,nbits,success\n");
    const uint64_t sizes[] = {24, 1000, 8000};
    Ptr<NistErrorRateModel> nist = CreateObject<NistErrorRateModel>();
    const uint64_t ofdm[] = {6, 9, 12, 18, 24, 36, 48, 54};
    for (uint64_t rate : ofdm)
    {
        WifiMode mode = OfdmPhy::GetOfdmRate(rate * 1000000, 20);
        WifiTxVector tx(mode, 0, WIFI_PREAMBLE_LONG, 800, 1, 1, 0, 20, false);
        for (int tenth = -50; tenth <= 300; tenth += 5)
        {
            double snrDb = tenth / 10.0;
            for (uint64_t nbits : sizes)
            {
                double csr = nist->GetChunkSuccessRate(mode, tx, std::pow(10.0, snrDb / 10.0), nbits);
                std::printf("nist,%g,%g,%lu,%.17g\n", double(rate), snrDb, nbits, csr);
            }
        }
    }
    const double dsss[] = {1, 2, 5.5, 11};
    for (double rate : dsss)
    {
        for (int tenth = -100; tenth <= 150; tenth += 5)
        {
            double snrDb = tenth / 10.0;
            double snr = std::pow(10.0, snrDb / 10.0);
            for (uint64_t nbits : sizes)
            {
                double csr = rate == 1    ? DsssErrorRateModel::GetDsssDbpskSuccessRate(snr, nbits)
                             : rate == 2  ? DsssErrorRateModel::GetDsssDqpskSuccessRate(snr, nbits)
                             : rate == 5.5 ? DsssErrorRateModel::GetDsssDqpskCck5_5SuccessRate(snr, nbits)
                                           : DsssErrorRateModel::GetDsssDqpskCck11SuccessRate(snr, nbits);
                std::printf("dsss,%g,%g,%lu,%.17g\n", rate, snrDb, nbits, csr);
            }
        }
    }
    Ptr<LrWpanErrorModel> lrwpan = CreateObject<LrWpanErrorModel>();
    for (int tenth = -100; tenth <= 100; tenth += 5)
    {
        double snrDb = tenth / 10.0;
        for (uint64_t nbits : sizes)
        {
            double csr = lrwpan->GetChunkSuccessRate(std::pow(10.0, snrDb / 10.0), nbits);
            std::printf("lrwpan,0.25,%g,%lu,%.17g\n", snrDb, nbits, csr);
        }
    }
    return 0;
}
