/*
 * commserver's ns-3 reference: delivered share against distance and payload size for two
 * 802.11a nodes at 6 Mb/s (issue 28).  Built against Debian's libns3-dev (ns-3 3.37) by
 * scripts/validate-ns3; its output is tests/core/data/ns3_wifi_a_6mbps.csv.
 *
 * One run per (scenario, distance, payload): node 0 broadcasts `packets` UDP datagrams of
 * `payload` bytes to node 1, one every 5 ms (no ACK, no retry, no queue build-up), and we
 * count what node 1's UDP socket receives.  Channel: YansWifiChannel, constant-speed
 * delay, LogDistancePropagationLossModel (exponent 3, 46.6777 dB at 1 m: ns-3's defaults),
 * optionally followed by NakagamiPropagationLossModel with m0 = m1 = m2 = 1 (Rayleigh).
 * PHY: YansWifiPhy defaults (16.0206 dBm, noise figure 7 dB, RxSensitivity -101 dBm),
 * NistErrorRateModel, with ns-3's default ThresholdPreambleDetectionModel (-82 dBm, 4 dB)
 * or with preamble detection disabled.  Each run has its own RngRun, so runs are
 * independent and the whole table is reproducible.
 *
 * Output (stdout), one CSV row per run:
 *   gate,fading,distance_m,payload_bytes,sent,received,rng_run
 */

#include "ns3/core-module.h"
#include "ns3/internet-module.h"
#include "ns3/mobility-module.h"
#include "ns3/network-module.h"
#include "ns3/propagation-module.h"
#include "ns3/wifi-module.h"

#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

using namespace ns3;

static uint32_t g_received = 0;

static void
Receive(Ptr<Socket> socket)
{
    while (socket->Recv())
    {
        ++g_received;
    }
}

static void
Send(Ptr<Socket> socket, uint32_t payload, uint32_t left, Time interval)
{
    if (left == 0)
    {
        return;
    }
    socket->Send(Create<Packet>(payload));
    Simulator::Schedule(interval, &Send, socket, payload, left - 1, interval);
}

static uint32_t
RunOnce(bool gate, bool nakagami, double distance, uint32_t payload, uint32_t packets)
{
    g_received = 0;
    NodeContainer nodes;
    nodes.Create(2);

    WifiHelper wifi;
    wifi.SetStandard(WIFI_STANDARD_80211a);
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode",
                                 StringValue("OfdmRate6Mbps"),
                                 "ControlMode",
                                 StringValue("OfdmRate6Mbps"));

    YansWifiChannelHelper channel;
    channel.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel");
    channel.AddPropagationLoss("ns3::LogDistancePropagationLossModel",
                               "Exponent",
                               DoubleValue(3.0),
                               "ReferenceDistance",
                               DoubleValue(1.0),
                               "ReferenceLoss",
                               DoubleValue(46.6777));
    if (nakagami)
    {
        channel.AddPropagationLoss("ns3::NakagamiPropagationLossModel",
                                   "m0",
                                   DoubleValue(1.0),
                                   "m1",
                                   DoubleValue(1.0),
                                   "m2",
                                   DoubleValue(1.0));
    }

    YansWifiPhyHelper phy;
    phy.SetChannel(channel.Create());
    phy.SetErrorRateModel("ns3::NistErrorRateModel");
    if (!gate)
    {
        phy.DisablePreambleDetectionModel();
    }

    WifiMacHelper mac;
    mac.SetType("ns3::AdhocWifiMac");
    NetDeviceContainer devices = wifi.Install(phy, mac, nodes);

    MobilityHelper mobility;
    Ptr<ListPositionAllocator> positions = CreateObject<ListPositionAllocator>();
    positions->Add(Vector(0.0, 0.0, 0.0));
    positions->Add(Vector(distance, 0.0, 0.0));
    mobility.SetPositionAllocator(positions);
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel");
    mobility.Install(nodes);

    InternetStackHelper internet;
    internet.Install(nodes);
    Ipv4AddressHelper ipv4;
    ipv4.SetBase("10.1.1.0", "255.255.255.0");
    ipv4.Assign(devices);

    TypeId tid = TypeId::LookupByName("ns3::UdpSocketFactory");
    Ptr<Socket> sink = Socket::CreateSocket(nodes.Get(1), tid);
    sink->Bind(InetSocketAddress(Ipv4Address::GetAny(), 9));
    sink->SetRecvCallback(MakeCallback(&Receive));

    Ptr<Socket> source = Socket::CreateSocket(nodes.Get(0), tid);
    source->SetAllowBroadcast(true);
    source->Connect(InetSocketAddress(Ipv4Address("255.255.255.255"), 9));

    Time interval = MilliSeconds(5);
    Simulator::Schedule(Seconds(1.0), &Send, source, payload, packets, interval);
    Simulator::Stop(Seconds(2.0) + interval * packets);
    Simulator::Run();
    Simulator::Destroy();
    return g_received;
}

static std::vector<double>
ParseList(const std::string& text)
{
    std::vector<double> out;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ','))
    {
        out.push_back(std::stod(item));
    }
    return out;
}

int
main(int argc, char* argv[])
{
    uint32_t packets = 10000;
    std::string distances = "30,32.5,35,37.5,40,42.5,45,47.5,50,51,52,52.5,55,57.5,60,62.5,65,"
                            "67.5,70,72.5,75,77.5,80,82.5,85,87.5,90,92.5,95,97.5,100,102.5,"
                            "104.5,105,107.5,110,112.5,115,117.5,120,122.5,125,127.5,130,135,140";
    std::string payloads = "32,64,256,1024";
    std::string scenarios = "gate,nogate,nakagami-gate,nakagami-nogate";
    CommandLine cmd(__FILE__);
    cmd.AddValue("packets", "datagrams per run", packets);
    cmd.AddValue("distances", "comma-separated distances in metres", distances);
    cmd.AddValue("payloads", "comma-separated UDP payload sizes in bytes", payloads);
    cmd.AddValue("scenarios", "comma-separated: gate, nogate, nakagami-gate, nakagami-nogate",
                 scenarios);
    uint64_t firstRun = 1;
    cmd.AddValue("first-run", "RngRun of the first run (then +1 per run)", firstRun);
    bool header = true;
    cmd.AddValue("header", "print the CSV header", header);
    cmd.Parse(argc, argv);

    if (header)
    {
        std::printf("gate,fading,distance_m,payload_bytes,sent,received,rng_run\n");
    }
    RngSeedManager::SetSeed(1);
    uint64_t run = firstRun;
    std::stringstream names(scenarios);
    std::string scenario;
    while (std::getline(names, scenario, ','))
    {
        bool nakagami = scenario.rfind("nakagami-", 0) == 0;
        bool gate = scenario == "gate" || scenario == "nakagami-gate";
        for (double payload : ParseList(payloads))
        {
            for (double distance : ParseList(distances))
            {
                RngSeedManager::SetRun(run);
                uint32_t got = RunOnce(gate, nakagami, distance, payload, packets);
                std::printf("%s,%s,%g,%u,%u,%u,%lu\n",
                            gate ? "on" : "off",
                            nakagami ? "nakagami1" : "none",
                            distance,
                            static_cast<uint32_t>(payload),
                            packets,
                            got,
                            static_cast<unsigned long>(run++));
                std::fflush(stdout);
            }
        }
    }
    return 0;
}
